"""Calibration of the unified (fisheye) model: residuals with an analytic Jacobian."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..cameras import Pinhole, UnifiedSpherical
from ..conventions import ZENITH_TOLERANCE
from .base import ModelCalibration, log_focal_shift
from .initial import pinhole_candidates
from .pinhole import pinhole_residuals
from .problem import F64, Problem, Samples, masked_residuals, robust_cost

__all__ = ["UnifiedCalibration", "unified_residuals"]


def unified_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of a unified camera and, on request, their Jacobian ``(2N, P)``.

    Notes
    -----
    With ``m = ((x − cx)/fx, (y − cy)/fy)``, ``r² = ‖m‖²``, ``D = 1 + (1 − ξ²) r²`` and
    ``λ = (ξ + √D)/(1 + r²)``, the unit ray is ``s = (λ m, λ − ξ)`` and ``sz + ξ = λ``.
    The projection's derivative along ``t = a − n s`` (``n = s·a``) is ``λ`` times
    ``u = (fx (ax − mx w), fy (ay − my w))`` with ``w = az + ξ n`` (``ξ = 0``: the
    pinhole). ``φ = atan2(n, ‖s × a‖)``, so ``∂φ = ∂n / ‖s × a‖`` (``s`` stays unit), and
    ``∂ψ = (ux ∂uy − uy ∂ux)/‖u‖²``. Pixels outside the image circle (``D ≤ 0``) or at
    the zenith get the constant residual of ``generic_residuals`` and zero gradient.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cx, cy, xi = (
        v[k] for k in ("roll", "pitch", "fx", "fy", "cx", "cy", "xi")
    )
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    mx = (samples.xy[:, 0] - cx) / fx
    my = (samples.xy[:, 1] - cy) / fy
    r2 = mx * mx + my * my
    disc = 1.0 + (1.0 - xi * xi) * r2
    inside = disc > 0
    sq = np.sqrt(np.where(inside, disc, 1.0))
    lam = (xi + sq) / (1.0 + r2)
    sx, sy, sz = lam * mx, lam * my, lam - xi
    n = sx * ax + sy * ay + sz * az
    cross_x = sy * az - sz * ay
    cross_y = sz * ax - sx * az
    cross_z = sx * ay - sy * ax
    c = np.sqrt(cross_x * cross_x + cross_y * cross_y + cross_z * cross_z)
    w = az + xi * n
    ux = fx * (ax - mx * w)
    uy = fy * (ay - my * w)
    u2 = ux * ux + uy * uy
    valid = inside & (c > ZENITH_TOLERANCE) & (u2 > 0)
    out = masked_residuals(samples, ux, uy, n, c, valid)
    if not jacobian:
        return out, None

    m = samples.count
    jac = np.zeros((2 * m, problem.size))
    safe_u2 = np.where(valid, u2, 1.0)
    safe_c = np.where(valid, c, 1.0)
    zeros = np.zeros(m)
    one_r2 = 1.0 + r2

    def put(
        col: int, dmx: Any, dmy: Any, dxi: float, da: tuple[float, float, float], dfx: Any, dfy: Any
    ) -> None:
        dr2 = 2.0 * (mx * dmx + my * dmy)
        d_disc = -2.0 * xi * dxi * r2 + (1.0 - xi * xi) * dr2
        dlam = (dxi + d_disc / (2.0 * sq)) / one_r2 - lam * dr2 / one_r2
        dsx = dlam * mx + lam * dmx
        dsy = dlam * my + lam * dmy
        dsz = dlam - dxi
        dn = dsx * ax + dsy * ay + dsz * az + sx * da[0] + sy * da[1] + sz * da[2]
        dw = da[2] + dxi * n + xi * dn
        dux = dfx * (ax - mx * w) + fx * (da[0] - dmx * w - mx * dw)
        duy = dfy * (ay - my * w) + fy * (da[1] - dmy * w - my * dw)
        jac[:m, col] = np.where(valid, samples.sqrt_up * (ux * duy - uy * dux) / safe_u2, 0.0)
        jac[m:, col] = np.where(valid, samples.sqrt_latitude * dn / safe_c, 0.0)

    no_a = (0.0, 0.0, 0.0)
    put(0, zeros, zeros, 0.0, (-cr * cp, sr * cp, 0.0), 0.0, 0.0)
    put(1, zeros, zeros, 0.0, (sr * sp, cr * sp, cp), 0.0, 0.0)
    if problem.separate_focals:
        put(2, -mx, zeros, 0.0, no_a, fx, 0.0)
        put(3, zeros, -my, 0.0, no_a, 0.0, fy)
        col = 4
    else:
        put(2, -mx, -my, 0.0, no_a, fx, fy)
        col = 3
    if problem.estimate_cx:
        put(col, np.full(m, -1.0 / fx), zeros, 0.0, no_a, 0.0, 0.0)
        col += 1
    if problem.estimate_cy:
        put(col, zeros, np.full(m, -1.0 / fy), 0.0, no_a, 0.0, 0.0)
        col += 1
    if "xi" in problem.own:
        put(col, zeros, zeros, 1.0, no_a, 0.0, 0.0)
    return out, jac


class UnifiedCalibration(ModelCalibration):
    """The unified model: closed-form residuals, starts from the pinhole's.

    ``unified_residuals``; the best pinhole start for each ξ of the model's start
    values (the focal scaled by ``1 + ξ``).
    """

    model = UnifiedSpherical
    analytic = True
    solves = 1
    coarse_to_fine = True  # its start is not exact: solved first on a thinned grid

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """Closed-form residuals and analytic Jacobian (``unified_residuals``)."""
        return unified_residuals(problem, samples, theta, jacobian=jacobian)

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """The best pinhole start, for every ξ start (or the fixed ξ)."""
        pinhole = dataclasses.replace(problem, model=Pinhole, own=(), fixed={})
        starts = pinhole_candidates(pinhole, samples)
        if not starts:
            return []
        costs = [
            robust_cost(pinhole_residuals(pinhole, samples, t)[0], loss, scale) for t in starts
        ]
        start = starts[int(np.argmin(costs))]
        found = []
        if "xi" in problem.own:
            for xi in problem.parameter("xi").start_values:
                theta = np.append(start, xi)
                log_focal_shift(theta, problem, math.log1p(xi))
                found.append(theta)
        else:
            theta = start.copy()
            log_focal_shift(theta, problem, math.log1p(problem.fixed["xi"]))
            found.append(theta)
        return found
