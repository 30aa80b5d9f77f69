"""Residuals of any model and their Jacobian by implicit differentiation of its unprojection.

The field at a pixel ``p`` depends on the parameters ``θ`` through the unit ray ``s(θ)``
that solves ``π(s; θ) = p`` (``π`` the model's projection) and through the world up
``a(roll, pitch)``. With the tangent toward the zenith ``t̂ = (a − n s)/c`` (``n = s·a``,
``c = ‖s × a‖``) and ``e = s × t̂``, the projection's derivative on the tangent plane of
``s`` is the 2 × 2 matrix ``M = [Dπ t̂, Dπ e]`` (the model's ``_differential_c``). Then:

- the predicted up is ``u = Dπ t̂`` (its direction) and the latitude ``φ = atan2(n, c)``;
- a parameter that moves the projection by ``g = ∂π/∂θ_i`` at the fixed ray moves the ray
  by ``ṡ = α t̂ + β e`` with ``(α, β) = −M⁻¹ g`` (implicit differentiation), so
  ``∂φ = α`` exactly. ``g`` is closed form for the focal lengths and the principal point
  (``π = K m(s)``); for a distortion model's coefficients it is ``K ∂D/∂c`` of the
  distortion map ``D`` (``Distortion.coefficient_jacobian``: polynomial or rational in each
  coefficient, every column in one call); for other models' own parameters central
  differences of the projection (two cameras, two projections);
- the up's angle ``ψ`` changes by ``(u × u̇)/‖u‖²`` with ``u̇ = D_s u [ṡ] + ∂u/∂θ_i``:
  the ray's share is linear in ``ṡ``, so ``D_s u [t̂]`` and ``D_s u [e]`` (central
  differences of ``s' ↦ Dπ(s') t̂(s')`` at ``normalise(s ± h t̂)``, ``normalise(s ± h e)``,
  ``h = RAY_STEP``, no unprojection) serve every column as ``α D_s u[t̂] + β D_s u[e]``;
  the explicit share ``∂u/∂θ_i`` at the fixed ray is ``u`` itself for a focal (no turn;
  ``(u_x, 0)`` and ``(0, u_y)`` for separate focals), 0 for the principal point,
  ``K ∂(J_D ṁ)/∂c`` for a distortion coefficient (the same closed forms, ``ṁ`` the
  undistorted point's derivative along ``t̂``), and central (one-sided second-order at a
  bound) differences of the differential of moved cameras for other own parameters;
- roll and pitch move only ``a``: ``∂φ = (s·∂a)/c`` and ``∂ψ = (∂a·e) det M / (c ‖Dπ t̂‖²)``.

So a Jacobian costs one unprojection (the residuals'; warm-started by Newton's method in
the plane from the samples' last rays for the distortion models) and one stacked call of
the projection's derivative (``u``, ``Dπ e`` and the four rays of the turn), plus one call
of the coefficients' closed forms for a distortion model, or two projections and two
differentials per own parameter for the others — where central differences of the whole
residual cost two unprojections per parameter.
"""

from __future__ import annotations

import dataclasses
import math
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
from .warm import warm_rays

__all__ = ["JACOBIAN_STEP", "implicit_residuals"]

#: Relative step of the central differences along a parameter (as the residuals' own).
JACOBIAN_STEP = 1e-6
#: Step (radians) of the central differences of the predicted up along the ray.
RAY_STEP = 1e-6

Vec = tuple[Any, Any, Any]
Bounds = tuple[float, float]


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


def _offsets(value: float, bounds: Bounds) -> tuple[float, tuple[float, ...], tuple[float, ...]]:
    """Step ``h``, the offsets of a difference inside ``bounds`` and their weights.

    ``h = JACOBIAN_STEP · max(1, |value|)``. Central ``(h, −h)`` inside; the one-sided
    second-order ``(0, ±h, ±2h)`` at a bound. The derivative is ``Σ w f(offset) / h``.
    """
    h = JACOBIAN_STEP * max(1.0, abs(value))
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

    def up_derivative(self, x: F64, y: F64, s: Vec, t: Vec, up: tuple[F64, F64]) -> tuple[F64, F64]:
        """``∂(Dπ t̂)/∂θ_k`` at the fixed rays ``s`` (``up``: the value at the parameter)."""
        h, offsets, weights = _offsets(self.value, self.bounds)
        gx, gy = np.zeros(s[0].shape), np.zeros(s[0].shape)
        for delta, weight in zip(offsets, weights, strict=True):
            qx, qy = up if delta == 0.0 else _along(self.camera(delta), x, y, s, t)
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


def _stacked(vectors: list[Vec]) -> Vec:
    """The vectors' components, each concatenated."""
    return (
        np.concatenate([v[0] for v in vectors]),
        np.concatenate([v[1] for v in vectors]),
        np.concatenate([v[2] for v in vectors]),
    )


def _along_many(
    camera: IntrinsicCamera, x: F64, y: F64, pairs: list[tuple[Vec, Vec]]
) -> list[tuple[F64, F64]]:
    """``Dπ(s)·d`` for several pairs of rays and directions of the samples, in one call.

    The pairs are stacked into one array (the kernels' cost at a few hundred samples is
    their fixed cost per call) and split again.
    """
    k = len(pairs)
    rays, tangents = (_stacked([pair[i] for pair in pairs]) for i in (0, 1))
    dx, dy = _along(camera, np.tile(x, k), np.tile(y, k), rays, tangents)
    return [(px, py) for px, py in zip(np.split(dx, k), np.split(dy, k), strict=True)]


def _ray_pairs(
    s: Vec, directions: tuple[Vec, ...], a: tuple[float, float, float]
) -> list[tuple[Vec, Vec]]:
    """The rays ``normalise(s ± h d)`` (``h = RAY_STEP``) with their tangents toward the zenith."""
    out = []
    for d in directions:
        for h in (RAY_STEP, -RAY_STEP):
            moved = _moved(s, d, h)
            out.append((moved, _frame(moved, a)[2]))
    return out


#: The slot of each own parameter in its model's distortion map, by model (None: not one
#: coefficient of a ``Distortion``, or not a distortion model).
_SLOTS: dict[tuple[type, str], str | None] = {}


def _distortion_slot(camera: IntrinsicCamera, name: str) -> str | None:
    """The coefficient of the camera's distortion map that its parameter ``name`` is.

    Read from the model's own map: the camera with every own parameter at 0 and ``name``
    at ½ must give a map with that one coefficient at ½. None for a model without a
    distortion map (``_distortion``) or a parameter that is not one coefficient of it.
    """
    key = (type(camera), name)
    if key not in _SLOTS:
        _SLOTS[key] = None
        probe = camera
        for p in camera.parameters:
            probe = _moved_camera(probe, p.name, 0.0)
        build = getattr(_moved_camera(probe, name, 0.5), "_distortion", None)
        if build is not None:
            terms = build()
            values = {
                **{f"a{i}": c for i, c in enumerate(terms.numerator, start=1)},
                **{f"b{i}": c for i, c in enumerate(terms.denominator, start=1)},
                "p1": terms.p1,
                "p2": terms.p2,
                **{f"s{i}": c for i, c in enumerate(terms.s, start=1)},
            }
            found = [k for k, c in values.items() if c == 0.5]
            rest = [c for k, c in values.items() if c != 0.5]
            if len(found) == 1 and not any(rest) and found[0] in terms.coefficient_slots:
                _SLOTS[key] = found[0]
    return _SLOTS[key]


def _coefficient_columns(
    camera: IntrinsicCamera, own: tuple[str, ...], s: Vec, t: Vec
) -> list[tuple[F64, F64, F64, F64]] | None:
    """Per own parameter ``∂D/∂c`` and ``∂(J_D ṁ)/∂c`` from the distortion's closed forms.

    ``ṁ``: the undistorted point's derivative along ``t̂``; in the plane's units, to be
    scaled by the focals. None unless every parameter is a coefficient of the camera's
    distortion map (``Distortion.coefficient_jacobian``).
    """
    slots = [_distortion_slot(camera, name) for name in own]
    to_plane = getattr(camera, "_to_plane_and_angle", None)
    along = getattr(camera, "_plane_differential", None)
    terms = getattr(camera, "_terms", None)
    if any(slot is None for slot in slots) or to_plane is None or along is None or terms is None:
        return None
    px, py, _, angle = to_plane(*s)  # the equidistant plane's θ once, for both (one atan2)
    dx, dy = along(*s, *t, angle)
    found = terms.coefficient_jacobian(
        px, py, dx, dy, tuple(slot for slot in slots if slot is not None)
    )
    return [found[slot] for slot in slots if slot is not None]


#: The residuals of this many recent parameter vectors are kept with the samples.
REMEMBERED = 8


def _remembered_key(problem: Problem, theta: F64, score: bool) -> tuple[object, ...]:
    """The key of a residual vector in ``Samples.warm``: the problem's layout and ``θ``."""
    fixed = tuple(sorted(problem.fixed.items()))
    layout = (problem.model, problem.names, problem.cx, problem.cy, fixed, score)
    return ("residuals", *layout, theta.tobytes())


def _remember(samples: Samples, key: tuple[object, ...], values: F64) -> None:
    """Keep ``values`` under ``key``, dropping the oldest beyond ``REMEMBERED``."""
    kept = [k for k in samples.warm if isinstance(k, tuple) and k[:1] == ("residuals",)]
    for old in kept[: max(0, len(kept) + 1 - REMEMBERED)]:
        del samples.warm[old]
    samples.warm[key] = values.copy()


#: The key in ``Samples.warm`` of the last exact evaluations' states (``_State``), by
#: ``_state_key``; the last ``STATES`` are kept.
_STATE = "implicit state"
STATES = 3


def _state_key(problem: Problem, values: dict[str, float]) -> tuple[object, ...]:
    """The key of an evaluation's state: the camera's values, whatever the problem's layout.

    ``values``: ``problem.raw(θ)``. The rays, frame and residuals depend only on the
    camera: a problem that estimates more of its parameters (``held.held_columns``) at
    the same camera finds them.
    """
    return (problem.model, tuple(sorted(values.items())))


def _kept_state(samples: Samples, key: tuple[object, ...]) -> _State | None:
    """The state kept under ``key`` (``_keep_state``), or None."""
    states = cast(dict[tuple[object, ...], _State], samples.warm.get(_STATE, {}))
    return states.get(key)


def _keep_state(samples: Samples, key: tuple[object, ...], state: _State) -> None:
    """Keep ``state`` under ``key``, dropping the oldest beyond ``STATES``."""
    states = cast(dict[tuple[object, ...], _State], samples.warm.setdefault(_STATE, {}))
    states.pop(key, None)
    states[key] = state
    for old in list(states)[: max(0, len(states) - STATES)]:
        del states[old]


@dataclasses.dataclass(frozen=True)
class _State:
    """What the residuals at ``θ`` computed and their Jacobian needs again.

    ``camera``; the world up ``a``; the unit rays ``s`` with ``rays_valid`` (the
    unprojection's); the frame ``c, t̂, e``; the predicted up ``(ux, uy)``; ``valid`` (the
    residuals' pixels); the residuals ``out``; ``lost``: a trial's bound counted some
    samples as unseen.
    """

    camera: IntrinsicCamera
    a: tuple[float, float, float]
    s: Vec
    rays_valid: Any
    c: Any
    t: Vec
    e: Vec
    ux: F64
    uy: F64
    valid: Any
    out: F64
    lost: bool
    #: ``Dπ e`` and the up at the rays of the turn, once a Jacobian here computed them
    turn: list[tuple[F64, F64]] = dataclasses.field(default_factory=list)


def _state(
    problem: Problem,
    samples: Samples,
    theta: F64,
    v: dict[str, float],
    *,
    jacobian: bool,
    score: bool,
    trial: bool,
) -> _State:
    """The rays, frame, up and residuals at ``θ`` (``implicit_residuals``' flags).

    ``v``: ``problem.raw(θ)``. Raises ``PFieldsError`` when ``θ`` is outside the model's domain.
    """
    camera = problem.camera(theta)
    a = _world_up(v["roll"], v["pitch"])
    x, y = samples.x, samples.y
    bounded = trial and not (jacobian or score)
    warm = warm_rays(camera, samples, problem.model, seeded=score and not jacobian, partial=bounded)
    lost = False  # samples counted as unseen by a trial's bound
    if warm is None:
        rx, ry, rz, valid = camera._unproject_c(x, y)
    else:
        (rx, ry, rz), valid = warm
        lost = not bool(np.all(valid))
    norm = np.sqrt(rx * rx + ry * ry + rz * rz)
    valid = np.asarray(valid) & np.isfinite(norm) & (norm > 0)
    rays_valid = valid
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
    return _State(camera, a, s, rays_valid, c, t, e, ux, uy, valid, out, lost)


def implicit_residuals(
    problem: Problem,
    samples: Samples,
    theta: F64,
    *,
    jacobian: bool = False,
    score: bool = False,
    trial: bool = False,
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of any model from its kernels and, on request, their Jacobian.

    See the module docstring. A parameter vector outside the model's domain sees no
    pixel (constant residuals, zero Jacobian); so does a pixel the camera cannot see.
    ``score``: residuals that rank a start (no Jacobian): a distortion model without usable
    last rays unprojects by Newton's method from the undistorted guess ``u = m`` (its own
    route when that does not converge), and the rays are not kept for the next evaluation
    (which starts from validated rays or the model's own route).
    ``trial``: residuals of a solver's trial step (no Jacobian), each at least as large in
    magnitude as the exact one: a distortion model's samples whose warm unprojection from
    the last rays does not converge get ``INVISIBLE_RESIDUAL`` (the largest a residual can
    be) instead of the model's own unprojection of the whole grid (its domain search and
    safeguarded solves: 10–50 ms where the warm route takes 1–2 ms). A trial that is
    rejected so is rejected exactly (its exact cost is no lower); one that is accepted is
    evaluated again, exactly, with its Jacobian. Not kept as the exact residuals.
    """
    m = samples.count
    key = _remembered_key(problem, theta, score)
    if not jacobian and key in samples.warm:  # a start scored twice (candidates, then best)
        return cast(F64, samples.warm[key]).copy(), None
    v = problem.raw(theta)
    state_key = _state_key(problem, v)
    kept = _kept_state(samples, state_key) if jacobian else None
    if kept is not None:
        # the accepted trial's Jacobian (or the held columns' at the solution): its rays,
        # frame and up as that evaluation computed them
        state = kept
    else:
        try:
            state = _state(problem, samples, theta, v, jacobian=jacobian, score=score, trial=trial)
        except PFieldsError:
            out = np.concatenate([samples.sqrt_up, samples.sqrt_latitude]) * INVISIBLE_RESIDUAL
            return out, (np.zeros((2 * m, problem.size)) if jacobian else None)
        if not score and bool(np.all(state.rays_valid)):  # the last rays every sample has
            samples.warm[problem.model] = (state.s, state.rays_valid)
    camera, s, t, e, c = state.camera, state.s, state.t, state.e, state.c
    ux, uy, valid, out = state.ux, state.uy, state.valid, state.out
    if not state.lost and not score:  # a Jacobian at this camera starts from here
        _keep_state(samples, state_key, state)
    if not jacobian:
        if not state.lost:  # a bound is not the exact residuals
            _remember(samples, key, out)
        return out, None

    a = state.a
    x, y = samples.x, samples.y
    # Dπ e and the up at the rays of the turn: one call (kept for another Jacobian here)
    if not state.turn:
        state.turn[:] = _along_many(camera, x, y, [(s, e), *_ray_pairs(s, (t, e), a)])
    (vx, vy), *moved = state.turn
    u2 = ux * ux + uy * uy
    det = ux * vy - uy * vx
    valid = valid & np.isfinite(det) & (det != 0)
    safe_det = np.where(valid, det, 1.0)
    safe_c = np.where(valid, c, 1.0)
    safe_u2 = np.where(valid, u2, 1.0)

    def turn(dx: F64, dy: F64) -> F64:
        """The up's angle change of a change ``(dx, dy)`` of the predicted up."""
        out: F64 = (ux * dy - uy * dx) / safe_u2
        return out

    # roll and pitch: only a moves
    sr, cr = math.sin(v["roll"]), math.cos(v["roll"])
    sp, cp = math.sin(v["pitch"]), math.cos(v["pitch"])
    d_psi_rows, d_phi_rows = [], []
    for da in ((-cr * cp, sr * cp, 0.0), (sr * sp, cr * sp, cp)):
        sda = s[0] * da[0] + s[1] * da[1] + s[2] * da[2]
        eda = e[0] * da[0] + e[1] * da[1] + e[2] * da[2]
        d_psi_rows.append(eda * det / (safe_c * safe_u2))
        d_phi_rows.append(sda / safe_c)

    # every other parameter moves the projection by g = ∂π/∂θ (rows of gx, gy) and may
    # turn the up at the fixed ray (explicit; 0 if None)
    fx, fy = v["fx"], v["fy"]
    zeros, ones = np.zeros(m), np.ones(m)
    gxs: list[Any] = []
    gys: list[Any] = []
    explicit: list[F64 | None] = []

    def column(gx: Any, gy: Any, turned: F64 | None) -> None:
        gxs.append(gx)
        gys.append(gy)
        explicit.append(turned)

    if problem.separate_focals:  # the up (fx·a, fy·b) turns when one focal moves
        column(x - v["cx"], zeros, turn(ux, zeros))
        column(zeros, y - v["cy"], turn(zeros, uy))
    else:  # the up scales: no turn
        column(x - v["cx"], y - v["cy"], None)
    if problem.estimate_cx:
        column(ones, zeros, None)
    if problem.estimate_cy:
        column(zeros, ones, None)
    closed = _coefficient_columns(camera, problem.own, s, t) if problem.own else None
    if closed is not None:
        for gx, gy, hx, hy in closed:
            column(fx * gx, fy * gy, turn(fx * hx, fy * hy))
    else:
        low, high = problem.bounds()
        for k in range(problem.own_start, problem.size):
            own = _OwnParameter(problem, camera, theta, k, (float(low[k]), float(high[k])))
            try:
                gx, gy = own.projection_derivative(s)
                dux, duy = own.up_derivative(x, y, s, t, (ux, uy))
            except PFieldsError:  # pragma: no cover - a step inside the bounds stays inside
                column(zeros, zeros, None)
                continue
            column(gx, gy, turn(dux, duy))

    # implicit differentiation, all columns at once: the ray moves by ṡ = α t̂ + β e with
    # (α, β) = −M⁻¹ g; the latitude by α, the up by α·turn_t + β·turn_e (its turn per radian
    # of the ray along t̂ and e, the camera fixed) plus the explicit turn
    h2 = 2 * RAY_STEP
    (ptx, pty), (qtx, qty), (pex, pey), (qex, qey) = moved
    turn_t = turn((ptx - qtx) / h2, (pty - qty) / h2)
    turn_e = turn((pex - qex) / h2, (pey - qey) / h2)
    g_x = np.array(gxs)
    g_y = np.array(gys)
    alpha = -(vy * g_x - vx * g_y) / safe_det
    beta = -(ux * g_y - uy * g_x) / safe_det
    d_psi = alpha * turn_t + beta * turn_e
    for k, turned in enumerate(explicit):
        if turned is not None:
            d_psi[k] += turned
    d_psi = np.concatenate([np.array(d_psi_rows), d_psi])
    d_phi = np.concatenate([np.array(d_phi_rows), alpha])
    w_up = np.where(valid, samples.sqrt_up, 0.0)
    w_lat = np.where(valid, samples.sqrt_latitude, 0.0)
    jac = np.empty((2 * m, problem.size))
    jac[:m] = np.where(np.isfinite(d_psi), w_up * d_psi, 0.0).T
    jac[m:] = np.where(np.isfinite(d_phi), w_lat * d_phi, 0.0).T
    return out, jac
