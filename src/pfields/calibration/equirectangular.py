"""Calibration of equirectangular cameras: residuals with an analytic Jacobian, grid starts."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._checks import check_finite
from ..cameras import Equirectangular
from ..conventions import ZENITH_TOLERANCE
from ..errors import InvalidTypeError
from .base import ModelCalibration, focal_index
from .initial import GRID_SAMPLES, TRUNCATE, VFOV_GRID, angles, thin
from .problem import F64, Problem, Samples, masked_residuals

__all__ = [
    "EquirectangularCalibration",
    "equirectangular_candidates",
    "equirectangular_residuals",
    "regauge",
]


def regauge(camera: Equirectangular, cx: float) -> Equirectangular:
    """The equirectangular camera with principal point ``cx`` whose field is ``camera``'s.

    A field does not determine an equirectangular camera's ``cx``: moving it by ``δ`` pixels
    moves every longitude by ``−δ/fx``, a turn of every ray about the camera's vertical
    axis, and the same turn of the world up ``a`` leaves every latitude and up vector as
    it was. ``calibrate`` therefore holds ``cx`` fixed (``initial``'s, or ``W/2``) and
    the roll and pitch it reports are relative to it; this gives the same fit for another
    ``cx`` (a known one), with ``a' = R_y((cx − camera.cx)/fx) a``.

    Parameters
    ----------
    camera : Equirectangular
        A plain camera (numbers, not a batch).
    cx : float
        The principal point to move to, pixels.

    Returns
    -------
    Equirectangular
        ``camera`` with ``cx`` and the roll and pitch of the turned world up; everything
        else unchanged. Its field equals ``camera``'s to rounding (a test checks 1e-12).

    Examples
    --------
    >>> import math, pfields as pf
    >>> cam = pf.Equirectangular(320, 240, 60.0, 60.0, 161.0, 120.0, roll=0.2, pitch=0.3)
    >>> fit = pf.calibrate(pf.perspective_field(cam), model="equirectangular").camera
    >>> fit.cx, round(regauge(fit, 161.0).roll, 9), round(regauge(fit, 161.0).pitch, 9)
    (160.0, 0.2, 0.3)
    """
    if not isinstance(camera, Equirectangular):
        raise InvalidTypeError(
            f"camera must be an Equirectangular camera; got {type(camera).__name__}"
        )
    cx = check_finite("cx", cx)
    shift = (float(camera.cx) - cx) / float(camera.fx)  # the longitude of a pixel grows by it
    a = np.asarray(camera.up_direction, dtype=np.float64)
    c, s = math.cos(shift), math.sin(shift)
    turned = np.array([c * a[0] + s * a[2], a[1], -s * a[0] + c * a[2]])
    roll, pitch = angles(turned)
    return dataclasses.replace(camera, cx=cx, roll=roll, pitch=pitch)


def equirectangular_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of an equirectangular camera and, on request, the Jacobian.

    Notes
    -----
    With longitude ``λ = (x − cx)/fx`` and latitude ``θ = (cy − y)/fy`` of the camera
    frame, the ray is ``r = (cos θ sin λ, −sin θ, cos θ cos λ)``; the unit tangents
    ``e_λ = (cos λ, 0, −sin λ)`` and ``e_θ = ∂r/∂θ`` give the projection's derivative
    along ``t = a − n r`` as ``(fx (a·e_λ)/cos θ, −fy (a·e_θ))``, i.e. the up vector
    ``u ∝ (fx A, −fy cos θ B)`` with ``A = a·e_λ``, ``B = a·e_θ``; ``φ = atan2(n, ‖r × a‖)``
    with ``n = r·a`` and ``∂φ = ∂n / ‖r × a‖``. ``cx`` is never a parameter here.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cy = (v[k] for k in ("roll", "pitch", "fx", "fy", "cy"))
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    lon = (samples.xy[:, 0] - problem.cx) / fx
    lat_c = (cy - samples.xy[:, 1]) / fy
    sl, cl = np.sin(lon), np.cos(lon)
    st, ct = np.sin(lat_c), np.cos(lat_c)
    rx, ry, rz = ct * sl, -st, ct * cl
    n = rx * ax + ry * ay + rz * az
    cross_x = ry * az - rz * ay
    cross_y = rz * ax - rx * az
    cross_z = rx * ay - ry * ax
    c = np.sqrt(cross_x * cross_x + cross_y * cross_y + cross_z * cross_z)
    big_a = ax * cl - az * sl
    big_b = -ax * st * sl - ay * ct - az * st * cl
    ux = fx * big_a
    uy = -fy * ct * big_b
    u2 = ux * ux + uy * uy
    valid = (np.abs(lat_c) <= math.pi / 2) & (ct > 0) & (c > ZENITH_TOLERANCE) & (u2 > 0)
    out = masked_residuals(samples, ux, uy, n, c, valid)
    if not jacobian:
        return out, None

    m = samples.count
    jac = np.zeros((2 * m, problem.size))
    safe_u2 = np.where(valid, u2, 1.0)
    safe_c = np.where(valid, c, 1.0)
    zeros = np.zeros(m)
    # partials of A, B, n with respect to λ and θ
    a_lon = -ax * sl - az * cl
    b_lon = -ax * st * cl + az * st * sl
    b_lat = -ax * ct * sl + ay * st - az * ct * cl
    n_lon = ct * (ax * cl - az * sl)
    n_lat = -st * (ax * sl + az * cl) - ay * ct

    def put(
        col: int, dlon: Any, dlat: Any, da: tuple[float, float, float], dfx: float, dfy: float
    ) -> None:
        d_a = da[0] * cl - da[2] * sl + a_lon * dlon
        d_b = -da[0] * st * sl - da[1] * ct - da[2] * st * cl + b_lat * dlat + b_lon * dlon
        dn = n_lon * dlon + n_lat * dlat + rx * da[0] + ry * da[1] + rz * da[2]
        dux = dfx * big_a + fx * d_a
        duy = -(dfy * ct * big_b - fy * st * dlat * big_b + fy * ct * d_b)
        jac[:m, col] = np.where(valid, samples.sqrt_up * (ux * duy - uy * dux) / safe_u2, 0.0)
        jac[m:, col] = np.where(valid, samples.sqrt_latitude * dn / safe_c, 0.0)

    no_a = (0.0, 0.0, 0.0)
    put(0, zeros, zeros, (-cr * cp, sr * cp, 0.0), 0.0, 0.0)
    put(1, zeros, zeros, (sr * sp, cr * sp, cp), 0.0, 0.0)
    # ∂λ/∂log fx = −λ, ∂θ/∂log fy = −θ, ∂θ/∂cy = 1/fy
    if problem.separate_focals:
        put(2, -lon, zeros, no_a, fx, 0.0)
        put(3, zeros, -lat_c, no_a, 0.0, fy)
        col = 4
    else:
        put(2, -lon, -lat_c, no_a, fx, fy)
        col = 3
    if problem.estimate_cy:
        put(col, zeros, np.full(m, 1.0 / fy), no_a, 0.0, 0.0)
    return out, jac


def equirectangular_candidates(problem: Problem, samples: Samples) -> list[F64]:
    """Candidate ``θ`` for an equirectangular camera.

    For a given focal (pixels per radian) and principal point the rays are known and
    ``sin φ = r·a`` is linear in the world up ``a``: solve it by weighted least squares
    for every focal on a grid and keep the best few.
    """
    idx = thin(samples, GRID_SAMPLES)
    xy, lat, w = samples.xy[idx], samples.latitude[idx], samples.weight[idx]
    s = np.sin(lat)
    out: list[tuple[float, F64]] = []
    for vfov in VFOV_GRID:
        f = problem.height / float(vfov)
        longitude = (xy[:, 0] - problem.cx) / f
        theta = (problem.cy - xy[:, 1]) / f
        c = np.cos(theta)
        r = np.stack([c * np.sin(longitude), -np.sin(theta), c * np.cos(longitude)], axis=1)
        rw = r * w[:, None]
        try:
            a = np.linalg.solve(rw.T @ r, rw.T @ s)
        except np.linalg.LinAlgError:
            continue
        norm = float(np.linalg.norm(a))
        if not (norm > 0 and math.isfinite(norm)):
            continue
        a /= norm
        error = np.abs(np.arcsin(np.clip(r @ a, -1, 1)) - lat)
        cost = float(np.minimum(error, TRUNCATE).mean())
        roll, pitch = angles(a)
        out.append((cost, problem.pack(roll, pitch, f, f, problem.cx, problem.cy)))
    out.sort(key=lambda item: item[0])
    return [theta for _, theta in out[:3]]


class EquirectangularCalibration(ModelCalibration):
    """Equirectangular cameras: closed-form residuals and grid starts.

    ``equirectangular_residuals`` and ``equirectangular_candidates``; ``cx`` is a
    gauge freedom and stays fixed.
    """

    model = Equirectangular
    analytic = True
    solves = 1
    coarse_to_fine = True  # its start is not exact: solved first on a thinned grid

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """Closed-form residuals and analytic Jacobian (``equirectangular_residuals``)."""
        return equirectangular_residuals(problem, samples, theta, jacobian=jacobian)

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """The best few focals of a grid (``equirectangular_candidates``)."""
        return equirectangular_candidates(problem, samples)

    def vfov_gradient(self, problem: Problem, theta: F64) -> F64:
        """``vfov = H / fy``: ``∂vfov/∂log fy = −H / fy``."""
        grad = np.zeros(problem.size)
        grad[focal_index(problem)] = -problem.height / problem.unpack(theta)["fy"]
        return grad
