"""Residuals of any model and their Jacobian by implicit differentiation of its unprojection.

The field at a pixel ``p`` depends on the parameters ``θ`` through the unit ray ``s(θ)``
that solves ``π(s; θ) = p`` (``π`` the model's projection) and through the world up
``a(roll, pitch)``. With the tangent toward the zenith ``t̂ = (a − n s)/c`` (``n = s·a``,
``c = ‖s × a‖``) and ``e = s × t̂``, the projection's derivative on the tangent plane of
``s`` is the 2 × 2 matrix ``M = [Dπ t̂, Dπ e]`` (the model's ``_differential_c``). Then:

- the predicted up is the direction of ``Dπ t̂`` and the latitude ``φ = atan2(n, c)``;
- a parameter that moves the projection by ``∂π/∂θ_i`` (closed form for the focal
  lengths and the principal point, ``π = K m(s)``; central differences of the cheap
  projection for the model's own parameters) moves the ray by
  ``ṡ = α t̂ + β e`` with ``(α, β) = −M⁻¹ ∂π/∂θ_i`` (implicit differentiation), so
  ``∂φ = α`` exactly;
- the up's angle changes along the curve ``h ↦ (normalise(s + h ṡ), θ + h e_i)``: its
  central difference needs the projection's derivative at two nearby rays and no
  unprojection (the curve follows ``s(θ)`` to first order, and the second-order
  deviation, even in ``h``, cancels in the central difference; so does it in the
  one-sided second-order difference used at a bound);
- roll and pitch move only ``a``: ``∂φ = (s·∂a)/c`` and ``∂ψ = (∂a·e) det M / (c ‖Dπ t̂‖²)``.

So a Jacobian costs one unprojection (the residuals') and, per parameter, two calls of the
projection's derivative (and two projections and two cameras for an own parameter), where
central differences of the whole residual cost two unprojections — Newton's method for most
lens models — per parameter.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np

from ..cameras import IntrinsicCamera, up_direction
from ..conventions import ZENITH_TOLERANCE
from ..errors import PFieldsError
from ..fields import FINITE_DIFFERENCE_STEP as FIELD_STEP
from .problem import (
    F64,
    INVISIBLE_RESIDUAL,
    Problem,
    Samples,
    masked_residuals,
    normalise_angles,
)

__all__ = ["JACOBIAN_STEP", "implicit_residuals"]

#: Relative step of the central differences along a parameter (as the residuals' own).
JACOBIAN_STEP = 1e-6

Vec = tuple[Any, Any, Any]
Bounds = tuple[float, float]
UpAt = Callable[[float, Vec], tuple[F64, F64]]


def _along(camera: IntrinsicCamera, x: F64, y: F64, s: Vec, t: Vec) -> tuple[F64, F64]:
    """``Dπ(s)·t``: the model's differential, or central differences of its projection."""
    if camera._has_differential:
        dx, dy = camera._differential_c(x, y, s[0], s[1], s[2], t[0], t[1], t[2])
        return np.asarray(dx, dtype=np.float64), np.asarray(dy, dtype=np.float64)
    h = FIELD_STEP
    xf, yf, _ = camera._project_near_c(x, y, *(s[k] + h * t[k] for k in range(3)))
    xb, yb, _ = camera._project_near_c(x, y, *(s[k] - h * t[k] for k in range(3)))
    return (xf - xb) / (2 * h), (yf - yb) / (2 * h)


def _frame(s: Vec, a: tuple[float, float, float]) -> tuple[Any, Any, Vec, Vec]:
    """``n = s·a``, ``c = ‖s × a‖``, ``t̂ = (a − n s)/c`` and ``e = s × t̂``."""
    n = s[0] * a[0] + s[1] * a[1] + s[2] * a[2]
    c1 = s[1] * a[2] - s[2] * a[1]
    c2 = s[2] * a[0] - s[0] * a[2]
    c3 = s[0] * a[1] - s[1] * a[0]
    c = np.sqrt(c1 * c1 + c2 * c2 + c3 * c3)
    inv = 1.0 / np.where(c > 0, c, 1.0)
    t = ((a[0] - n * s[0]) * inv, (a[1] - n * s[1]) * inv, (a[2] - n * s[2]) * inv)
    e = (
        s[1] * t[2] - s[2] * t[1],
        s[2] * t[0] - s[0] * t[2],
        s[0] * t[1] - s[1] * t[0],
    )
    return n, c, t, e


def _up_at(
    camera: IntrinsicCamera, x: F64, y: F64, s: Vec, a: tuple[float, float, float]
) -> tuple[F64, F64]:
    """The (unnormalised) predicted up ``Dπ t̂`` at a unit ray ``s``."""
    _, _, t, _ = _frame(s, a)
    return _along(camera, x, y, s, t)


def _moved(s: Vec, d: Vec, h: float) -> Vec:
    """``normalise(s + h d)``."""
    m = (s[0] + h * d[0], s[1] + h * d[1], s[2] + h * d[2])
    inv = 1.0 / np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    return m[0] * inv, m[1] * inv, m[2] * inv


def _world_up(roll: float, pitch: float) -> tuple[float, float, float]:
    """The world up in the camera frame (``pfields.up_direction``), as numbers.

    Any ``(roll, pitch)`` of the solver: the same up as its normalised angles (a pitch
    beyond ±π/2 is refused by ``up_direction``).
    """
    ax, ay, az = (float(c) for c in up_direction(*normalise_angles(roll, pitch)))
    return ax, ay, az


def _largest(values: F64, valid: Any) -> float:
    """The 90th percentile of ``|values|`` over the valid pixels (0 if none).

    Not the maximum: one pixel next to a fold of the model (where the ray moves fast)
    must not shrink the step of every pixel into rounding.
    """
    picked = np.abs(values[valid])
    return float(np.percentile(picked, 90)) if picked.size else 0.0


def _offsets(
    value: float, bounds: Bounds, rate: float = 0.0
) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """Step ``h``, the offsets of a difference inside ``bounds`` and their weights.

    ``h = JACOBIAN_STEP · max(1, |value|)``, or ``JACOBIAN_STEP / rate`` if smaller.
    Central ``(h, −h)`` inside; the one-sided second-order ``(0, ±h, ±2h)`` at a bound.
    The derivative is ``Σ w f(offset) / h``.
    """
    h = JACOBIAN_STEP * max(1.0, abs(value))
    if rate * h > JACOBIAN_STEP:
        h = JACOBIAN_STEP / rate
    low, high = bounds
    if value + 2 * h > high:
        return h, (0.0, -h, -2 * h), (1.5, -2.0, 0.5)
    if value - h < low:
        return h, (0.0, h, 2 * h), (-1.5, 2.0, -0.5)
    return h, (h, -h), (0.5, -0.5)


class _OwnParameter:
    """One of the model's own parameters: the cameras of its steps, cached by offset."""

    def __init__(
        self, problem: Problem, camera: IntrinsicCamera, theta: F64, index: int, bounds: Bounds
    ) -> None:
        self.problem, self.theta, self.index, self.bounds = problem, theta, index, bounds
        self.value = float(theta[index])
        self._cameras: dict[float, IntrinsicCamera] = {0.0: camera}

    def camera(self, delta: float) -> IntrinsicCamera:
        """The camera with this parameter moved by ``delta`` (inside its bounds)."""
        if delta not in self._cameras:
            name = self.problem.names[self.index]
            self._cameras[delta] = _moved_camera(self._cameras[0.0], name, self.value + delta)
        return self._cameras[delta]

    def projection_derivative(self, s: Vec) -> tuple[F64, F64]:
        """``∂π/∂θ_k`` at the rays ``s``: differences of the projection (no unprojection)."""
        h, offsets, weights = _offsets(self.value, self.bounds)
        gx, gy = np.zeros(s[0].shape), np.zeros(s[0].shape)
        for delta, weight in zip(offsets, weights, strict=True):
            qx, qy = _projected(self.camera(delta), s)
            gx += weight * qx
            gy += weight * qy
        return gx / h, gy / h


def _moved_camera(camera: IntrinsicCamera, name: str, value: float) -> IntrinsicCamera:
    """``camera`` with one own parameter set to ``value`` in its domain, not validated again.

    A plain camera's validation (every parameter checked, the dataclass rebuilt) costs
    more than the kernels of a Jacobian column on a coarse grid; the step stays inside the
    bounds, which are the parameter's domain, so the result is a valid camera. The fields
    are copied, the caches (distortion terms, domains) are not.
    """
    new = object.__new__(type(camera))
    for f in dataclasses.fields(camera):
        object.__setattr__(new, f.name, getattr(camera, f.name))
    object.__setattr__(new, name, float(value))
    object.__setattr__(new, "_batch_shape", ())
    object.__setattr__(new, "_arrays", False)
    return new


def _projected(camera: IntrinsicCamera, s: Vec) -> tuple[F64, F64]:
    """The pixels of rays ``s``, without the model's domain test.

    The distortion family (``_to_plane``, ``_distort``: Brown–Conrady, the thin-prism
    fisheyes) maps the plane's point through its distortion; its domain (the fold of the
    distortion, a search on the host per set of coefficients) is not needed for a
    derivative and would cost more than the whole Jacobian. Other models: ``_project_c``.
    """
    to_plane = getattr(camera, "_to_plane", None)
    distort = getattr(camera, "_distort", None)
    if to_plane is not None and distort is not None:
        px, py, _ = to_plane(*s)
        xd, yd, *_ = distort(px, py, jacobian=False)
        return camera.fx * xd + camera.cx, camera.fy * yd + camera.cy
    qx, qy, _ = camera._project_c(*s)
    return np.asarray(qx, dtype=np.float64), np.asarray(qy, dtype=np.float64)


#: Newton steps of a warm-started unprojection (from rays of nearby parameters).
WARM_STEPS = 4
#: A warm-started unprojection must reproduce the pixel to this, in the plane's units.
WARM_TOLERANCE = 1e-12


def _warm_rays(
    camera: IntrinsicCamera, samples: Samples, model: type[IntrinsicCamera]
) -> tuple[Vec, Any] | None:
    """The rays of the samples by Newton's method in the plane from the last rays, or None.

    For the distortion family (``_to_plane``, ``_distort``, ``_from_plane``), whose own
    unprojection first decides its domain on the host (the fold of the distortion: a
    search per set of coefficients, costlier than a whole evaluation): the last rays of the
    samples for this model (an LM step away) are mapped to the plane and refined by
    ``u ← u − J_D(u)⁻¹ (D(u) − m)``. Used only when every sample was valid there and every
    one converges to ``WARM_TOLERANCE`` with the distortion's orientation kept
    (``det J_D > 0``: no fold crossed); else None (the model's own unprojection).
    """
    to_plane = getattr(camera, "_to_plane", None)
    distort = getattr(camera, "_distort", None)
    from_plane = getattr(camera, "_from_plane", None)
    last = samples.warm.get(model)
    if to_plane is None or distort is None or from_plane is None or last is None:
        return None
    s0, valid0 = cast(tuple[Vec, Any], last)
    if not bool(np.all(valid0)):
        return None
    ux, uy, front = to_plane(*s0)
    mx = (samples.x - camera.cx) / camera.fx
    my = (samples.y - camera.cy) / camera.fy
    for _ in range(WARM_STEPS):
        xd, yd, j11, j12, j21, j22 = distort(ux, uy, jacobian=True)
        det = j11 * j22 - j12 * j21
        inv = 1.0 / np.where(det != 0, det, 1.0)
        rx, ry = xd - mx, yd - my
        ux = ux - (j22 * rx - j12 * ry) * inv
        uy = uy - (j11 * ry - j21 * rx) * inv
    xd, yd, j11, j12, j21, j22 = distort(ux, uy, jacobian=True)
    error = np.hypot(xd - mx, yd - my)
    ok = front & (j11 * j22 - j12 * j21 > 0) & (error <= WARM_TOLERANCE * (1.0 + np.hypot(mx, my)))
    if not bool(np.all(ok)):
        return None
    return from_plane(ux, uy), ok


def implicit_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of any model from its kernels and, on request, their Jacobian.

    See the module docstring. A parameter vector outside the model's domain sees no
    pixel (constant residuals, zero Jacobian); so does a pixel the camera cannot see.
    """
    m = samples.count
    try:
        camera = problem.camera(theta)
    except PFieldsError:
        out = np.concatenate([samples.sqrt_up, samples.sqrt_latitude]) * INVISIBLE_RESIDUAL
        return out, (np.zeros((2 * m, problem.size)) if jacobian else None)
    v = problem.raw(theta)
    a = _world_up(v["roll"], v["pitch"])
    x, y = samples.x, samples.y
    warm = _warm_rays(camera, samples, problem.model)
    if warm is None:
        rx, ry, rz, valid = camera._unproject_c(x, y)
    else:
        (rx, ry, rz), valid = warm
    norm = np.sqrt(rx * rx + ry * ry + rz * rz)
    valid = np.asarray(valid) & np.isfinite(norm) & (norm > 0)
    inv = 1.0 / np.where(valid, norm, 1.0)
    s: Vec = (
        np.where(valid, rx * inv, 0.0),
        np.where(valid, ry * inv, 0.0),
        np.where(valid, rz * inv, 1.0),
    )
    n, c, t, e = _frame(s, a)
    ux, uy = _along(camera, x, y, s, t)
    u2 = ux * ux + uy * uy
    valid = valid & (c > ZENITH_TOLERANCE) & np.isfinite(u2) & (u2 > 0)
    out = masked_residuals(samples, ux, uy, n, c, valid)
    samples.warm[problem.model] = (s, valid)
    if not jacobian:
        return out, None

    jac_t = np.zeros((problem.size, 2 * m))
    vx, vy = _along(camera, x, y, s, e)
    det = ux * vy - uy * vx
    valid = valid & np.isfinite(det) & (det != 0)
    safe_det = np.where(valid, det, 1.0)
    safe_c = np.where(valid, c, 1.0)
    safe_u2 = np.where(valid, u2, 1.0)
    w_up = np.where(valid, samples.sqrt_up, 0.0)
    w_lat = np.where(valid, samples.sqrt_latitude, 0.0)

    def put(col: int, d_psi: F64, d_phi: F64) -> None:
        jac_t[col, :m] = np.where(np.isfinite(d_psi), w_up * d_psi, 0.0)
        jac_t[col, m:] = np.where(np.isfinite(d_phi), w_lat * d_phi, 0.0)

    # roll and pitch: only a moves
    sr, cr = math.sin(v["roll"]), math.cos(v["roll"])
    sp, cp = math.sin(v["pitch"]), math.cos(v["pitch"])
    for col, da in ((0, (-cr * cp, sr * cp, 0.0)), (1, (sr * sp, cr * sp, cp))):
        sda = s[0] * da[0] + s[1] * da[1] + s[2] * da[2]
        eda = e[0] * da[0] + e[1] * da[1] + e[2] * da[2]
        put(col, eda * det / (safe_c * safe_u2), sda / safe_c)

    def implicit(col: int, gx: F64, gy: F64, up_at: UpAt, value: float, bounds: Bounds) -> None:
        """Column ``col`` of a parameter that moves the projection by ``(gx, gy)``.

        ``up_at(δ, s')``: the predicted up at the ray ``s'`` with the parameter moved by δ.
        The step is the smaller of ``JACOBIAN_STEP · max(1, |value|)`` and the one that
        moves a latitude by ``JACOBIAN_STEP`` rad (a distortion term of a high power moves
        the field a lot per unit: its difference would leave the linear range).
        """
        alpha = -(vy * gx - vx * gy) / safe_det
        beta = -(ux * gy - uy * gx) / safe_det
        d = tuple(alpha * t[k] + beta * e[k] for k in range(3))
        h, offsets, weights = _offsets(value, bounds, _largest(alpha, valid))
        d_psi = np.zeros(m)
        for delta, weight in zip(offsets, weights, strict=True):
            if delta == 0.0:
                continue  # the angle relative to the up at δ = 0 is 0 there
            px, py = up_at(delta, _moved(s, d, delta))
            d_psi += weight * np.arctan2(ux * py - uy * px, ux * px + uy * py)
        put(col, d_psi / h, alpha)

    fx, fy = v["fx"], v["fy"]
    low, high = problem.bounds()

    def focal_up(sx: float, sy: float) -> UpAt:
        def up(delta: float, moved: Vec) -> tuple[F64, F64]:
            px, py = _up_at(camera, x, y, moved, a)
            return px * math.exp(sx * delta), py * math.exp(sy * delta)

        return up

    def plain_up(delta: float, moved: Vec) -> tuple[F64, F64]:
        return _up_at(camera, x, y, moved, a)

    zeros, ones = np.zeros(m), np.ones(m)
    free = (-math.inf, math.inf)
    bounds_fx = (float(low[2]), float(high[2]))
    if problem.separate_focals:
        bounds_fy = (float(low[3]), float(high[3]))
        implicit(2, x - v["cx"], zeros, focal_up(1.0, 0.0), math.log(fx), bounds_fx)
        implicit(3, zeros, y - v["cy"], focal_up(0.0, 1.0), math.log(fy), bounds_fy)
        col = 4
    else:
        implicit(2, x - v["cx"], y - v["cy"], plain_up, math.log(fx), bounds_fx)
        col = 3
    if problem.estimate_cx:
        implicit(col, ones, zeros, plain_up, v["cx"], free)
        col += 1
    if problem.estimate_cy:
        implicit(col, zeros, ones, plain_up, v["cy"], free)
        col += 1
    for k in range(col, problem.size):
        own = _OwnParameter(problem, camera, theta, k, (float(low[k]), float(high[k])))
        try:
            gx, gy = own.projection_derivative(s)
        except PFieldsError:  # pragma: no cover - a step inside the bounds stays in the domain
            continue

        def own_up(delta: float, moved: Vec, own: _OwnParameter = own) -> tuple[F64, F64]:
            return _up_at(own.camera(delta), x, y, moved, a)

        implicit(k, gx, gy, own_up, own.value, own.bounds)
    return out, jac_t.T
