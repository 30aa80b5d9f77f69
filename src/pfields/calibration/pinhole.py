"""Calibration of the pinhole: closed-form residuals, analytic Jacobian, closed-form starts."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..cameras import Pinhole
from .base import ModelCalibration, focal_index
from .initial import pinhole_candidates
from .problem import F64, Problem, Samples

__all__ = ["PinholeCalibration", "pinhole_residuals"]

#: Smallest ``‖q × a‖`` used in the latitude derivative (the zenith pixel's kink).
_TINY = 1e-12


def pinhole_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of a pinhole and, on request, their Jacobian ``(2N, P)``.

    Notes
    -----
    With ``q = (xn, yn, 1)``, ``xn = (x − cx)/fx``, ``yn = (y − cy)/fy`` and world up
    ``a``, the predicted up is ``u = (fx (ax − xn az), fy (ay − yn az))`` and the latitude
    ``φ = atan2(n, c)`` with ``n = q·a`` and ``c = ‖q × a‖``. For a parameter ``t``:
    ``∂ψ = (ux ∂uy − uy ∂ux) / ‖u‖²`` (ψ the angle of ``u``; the scale of ``u`` drops out)
    and ``∂φ = (∂n − n (q·∂q)/‖q‖²) / c``.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cx, cy = (v[k] for k in ("roll", "pitch", "fx", "fy", "cx", "cy"))
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    xn = (samples.xy[:, 0] - cx) / fx
    yn = (samples.xy[:, 1] - cy) / fy
    ux = fx * (ax - xn * az)
    uy = fy * (ay - yn * az)
    # q × a = (yn az − ay, ax − xn az, xn ay − yn ax) = (−uy/fy, ux/fx, xn ay − yn ax)
    c3 = xn * ay - yn * ax
    c = np.sqrt((uy / fy) ** 2 + (ux / fx) ** 2 + c3 * c3)
    n = xn * ax + yn * ay + az
    obs = samples.up
    cross = obs[:, 0] * uy - obs[:, 1] * ux
    dot = obs[:, 0] * ux + obs[:, 1] * uy
    e_up = np.arctan2(cross, dot)
    e_lat = np.arctan2(n, c) - samples.latitude
    residuals = np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])
    if not jacobian:
        return residuals, None

    m = samples.count
    jac = np.empty((2 * m, problem.size))
    u2 = ux * ux + uy * uy
    u2 = np.where(u2 > 0, u2, _TINY)
    q2 = xn * xn + yn * yn + 1.0
    cc = np.maximum(c, _TINY)
    zeros = np.zeros(m)

    def put(col: int, dux: Any, duy: Any, dn: Any, qdq: Any) -> None:
        jac[:m, col] = samples.sqrt_up * (ux * duy - uy * dux) / u2
        jac[m:, col] = samples.sqrt_latitude * (dn - n * qdq / q2) / cc

    # roll: ∂a = (−cr cp, sr cp, 0)
    dax, day = -cr * cp, sr * cp
    put(0, fx * dax, fy * day, xn * dax + yn * day, zeros)
    # pitch: ∂a = (sr sp, cr sp, cp)
    dax, day, daz = sr * sp, cr * sp, cp
    put(1, fx * (dax - xn * daz), fy * (day - yn * daz), xn * dax + yn * day + daz, zeros)
    # log focal(s): ∂xn/∂log fx = −xn, so ∂ux = fx ax, ∂n = −xn ax, q·∂q = −xn²
    if problem.separate_focals:
        put(2, fx * ax, zeros, -xn * ax, -xn * xn)
        put(3, zeros, fy * ay, -yn * ay, -yn * yn)
        col = 4
    else:
        put(2, fx * ax, fy * ay, -xn * ax - yn * ay, -xn * xn - yn * yn)
        col = 3
    # principal point: ∂xn/∂cx = −1/fx, so ∂ux = az, ∂n = −ax/fx, q·∂q = −xn/fx
    if problem.estimate_cx:
        put(col, np.full(m, az), zeros, np.full(m, -ax / fx), -xn / fx)
        col += 1
    if problem.estimate_cy:
        put(col, zeros, np.full(m, az), np.full(m, -ay / fy), -yn / fy)
    return residuals, jac


class PinholeCalibration(ModelCalibration):
    """The pinhole: closed-form residuals and starts.

    ``pinhole_residuals`` and the starts of
    ``pinhole_candidates`` (latitude conic, vanishing
    point, the paper's heuristic).
    """

    model = Pinhole
    analytic = True

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """Closed-form residuals and analytic Jacobian (``pinhole_residuals``)."""
        return pinhole_residuals(problem, samples, theta, jacobian=jacobian)

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """The closed-form starts of ``pinhole_candidates``."""
        return pinhole_candidates(problem, samples)

    def vfov_gradient(self, problem: Problem, theta: F64) -> F64:
        """``vfov = 2 atan(H / (2 fy))``: ``∂vfov/∂log fy = −2t / (1 + t²)``, ``t = H/(2 fy)``."""
        grad = np.zeros(problem.size)
        t = problem.height / (2.0 * problem.unpack(theta)["fy"])
        grad[focal_index(problem)] = -2.0 * t / (1.0 + t * t)
        return grad
