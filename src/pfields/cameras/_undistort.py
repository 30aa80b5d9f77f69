"""The inverse of a distortion map on the array API: undistortion for batches and tensors.

The distortion models' generic route (``docs/backends.md``) inverts ``D(u) = m`` for the
undistorted point ``u`` of a distorted point ``m`` with Newton's method and the analytic
Jacobian, on any namespace:

1. on **detached** values, from the radial inverse along the point's direction, to at most
   ``PLANAR_ITERATIONS`` steps (after ``NEWTON`` of them inside a trust region of
   ``TRUST_FRACTION`` of the radius, at least ``TRUST_FLOOR``), each point frozen by
   ``where`` once converged or stalled (no residual smaller by ``STALL_PROGRESS`` in
   ``STALL_STEPS`` steps);
   the loop stops early when every point is frozen; then one more Newton step from the
   last residual and Jacobian (no new evaluation) takes the points to rounding;
2. the domain (the fold's disc, the radius beyond which no point has a preimage in it, the
   round-trip limit) is decided per camera on the host and enters as arrays of the batch
   ([`Domain`][pfields.cameras._undistort.Domain]);
3. **one final attached Newton step** from the detached solution, with the attached
   coefficients and target, when gradients are recorded: at a converged solution it is
   the implicit derivative ``du/dθ = −(∂D/∂u)⁻¹ ∂D/∂θ``.

A point is valid where it converged to within the round-trip limit, inside the fold's
disc, with a positive Jacobian determinant: the rules of the NumPy fast path
(``_distortion_lens``), which shares ``trust_step`` with this module.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._backend import Array, detach, is_array, namespace, requires_grad, to_numpy
from ._distortion import CONDITION_LIMIT, Distortion
from ._math import norm2, ratio

__all__ = [
    "COMPACT",
    "COMPACT_MIN",
    "FIRST_GUESS_STEPS",
    "FIXED_POINT_STEPS",
    "NEWTON",
    "OUTSIDE_AZIMUTHS",
    "PLANAR_ITERATIONS",
    "ROUND_TRIP_PIXELS",
    "STALL_PROGRESS",
    "STALL_STEPS",
    "TOLERANCE_ULPS",
    "TRUST_FLOOR",
    "TRUST_FRACTION",
    "Domain",
    "accepted",
    "host_domain",
    "inside_fold_image",
    "trust_step",
    "undistort_any",
]

#: Newton iterations before the trust region (and before stalled points stop).
NEWTON = 8
#: Iterations of the 2-D inversion at most (Newton, then steps in a trust region).
PLANAR_ITERATIONS = 60
#: A point whose residual did not decrease for this many steps (after ``NEWTON``) stops ...
STALL_STEPS = 3
#: ... a decrease by less than this fraction of the smallest residual so far counting as
#: none (a point pulled back toward the fold's rim step after step halves its distance to
#: the rim while its residual tends to a positive limit: 40 steps to rounding, alone).
STALL_PROGRESS = 1e-3
#: The trust region: steps of at most this fraction of the point's radius ...
TRUST_FRACTION = 0.1
#: ... and at least this length (normalised units).
TRUST_FLOOR = 0.1
#: A converged inversion's residual, in units of the dtype's epsilon times the radius.
TOLERANCE_ULPS = 64
#: The first guess clamps the radius to this fraction of the radial part's largest image.
_INSIDE_RADIAL_IMAGE = 1.0 - 1e-9
#: The points left go on alone when they are at most 1/COMPACT of at least COMPACT_MIN.
COMPACT = 8
COMPACT_MIN = 4096
#: Newton steps of the radial first guess at most (the 2-D iteration refines it).
FIRST_GUESS_STEPS = 3
#: A valid pixel's undistorted point projects back to within this many pixels.
ROUND_TRIP_PIXELS = 1e-9
#: Azimuths of the fold image's table (``Domain.outside``) ...
OUTSIDE_AZIMUTHS = 1024
#: ... made from this many points of the fold circle's image (chords within ~3e-7 of the
#: curve), enlarged by this relative margin: points beyond it are not tried.
_OUTSIDE_SAMPLES = 4096
_OUTSIDE_MARGIN = 1e-6
#: Fixed-point steps that undo tangential and prism terms acting after the radial part.
FIXED_POINT_STEPS = 4


@dataclasses.dataclass(frozen=True)
class Domain:
    """Per camera quantities of the inversion, decided on the host (arrays of the batch).

    Each is a number (one plain camera), a 0-d array or a ``(B, 1)`` array.

    Attributes
    ----------
    fold : array
        Radius of the undistorted disc the inverse lives in (``fold_radius``).
    radial_limit, radial_image : array
        The radial part's own fold radius and its image radius there.
    residual : array
        The round-trip limit ``ROUND_TRIP_PIXELS / max(fx, fy)`` (normalised units).
    outside : array
        The radius of the fold circle's image (a star-shaped curve, with a margin) at
        ``OUTSIDE_AZIMUTHS`` equally spaced azimuths from ``−π`` to ``π`` (both ends):
        shape ``(B, OUTSIDE_AZIMUTHS + 1)`` or ``(OUTSIDE_AZIMUTHS + 1,)``. Points beyond
        it have no undistorted point in the disc and are not tried.
    """

    fold: Any
    radial_limit: Any
    radial_image: Any
    residual: Any
    outside: Any


def accepted(
    err: Array,
    residual: Any,
    tr: Array,
    ux: Array,
    uy: Array,
    jacobian: tuple[Array, Array, Array, Array],
) -> Array:
    """Where a converged inversion's residual ``err`` makes its point valid.

    With ``spread = ‖∂D/∂u‖·‖u‖∞`` (how far the rounding of ``u`` alone moves ``D(u)``,
    relative to ``ε``): the residual is within ``max(residual, TOLERANCE_ULPS·ε·(|m| +
    spread))``, and the map is not so steep there that this lets the round trip's pixel
    drift: ``spread ≤ CONDITION_LIMIT·|m|`` (next to a pole of the rational factor it is
    not). Both are smooth in the point, so routes that round differently agree.
    """
    xp = namespace(err, tr, ux, uy)
    eps = float(xp.finfo(tr.dtype).eps)
    j11, j12, j21, j22 = jacobian
    norm = xp.maximum(xp.abs(j11) + xp.abs(j12), xp.abs(j21) + xp.abs(j22))
    spread = norm * xp.maximum(xp.abs(ux), xp.abs(uy))
    limit = xp.maximum(residual, (TOLERANCE_ULPS * eps) * (tr + spread))
    out: Array = (err <= limit) & (spread <= CONDITION_LIMIT * tr)
    return out


def trust_step(
    ux: Array, uy: Array, step_x: Array, step_y: Array, fold: Any, trusted: bool
) -> tuple[Array, Array]:
    """``u − step``, the step capped to the trust region (if ``trusted``), kept in the disc.

    Points that would leave the disc of radius ``fold`` are pulled back halfway from the
    current point's radius to the rim (a non-finite step stays non-finite).
    """
    xp = namespace(ux, uy, step_x, step_y)
    if trusted:
        limit = xp.maximum(TRUST_FRACTION * norm2(ux, uy), TRUST_FLOOR)
        length = norm2(step_x, step_y)
        long = length > limit
        shrink = xp.where(long, limit / xp.where(long, length, 1.0), 1.0)
        shrink = xp.where(xp.isfinite(shrink), shrink, 0.0)
        step_x, step_y = shrink * step_x, shrink * step_y
    nx, ny = ux - step_x, uy - step_y
    r2 = nx * nx + ny * ny
    out = ~(r2 < fold * fold)
    if not bool(xp.any(out)):  # nothing to pull back (the common case; the same result)
        return nx, ny
    start = xp.minimum(norm2(ux, uy), fold)
    k = 0.5 * (start + fold) / xp.sqrt(xp.where(out, r2, 1.0))
    k = xp.where(xp.isfinite(k), k, 0.0)
    return xp.where(out, k * nx, nx), xp.where(out, k * ny, ny)


def _plain_cameras(camera: Any) -> list[Any]:
    """The plain cameras of a batch (or of a camera with array parameters), from host copies."""
    host: dict[str, Any] = {}
    for name in camera._batch_fields():
        value = getattr(camera, name)
        host[name] = np.reshape(to_numpy(value), -1) if is_array(value) else value
    n = camera.batch_shape[0] if camera.batch_shape else 1
    out = []
    for i in range(n):
        values = {
            k: float(v[i if v.size > 1 else 0]) if isinstance(v, np.ndarray) else float(v)
            for k, v in host.items()
        }
        out.append(type(camera)(camera.width, camera.height, **values))
    return out


def host_domain(camera: Any) -> Domain:
    """The ``Domain`` of a distortion camera's batch, as arrays of its parameters.

    Per plain camera on the host: the fold radius, the radial part's limit and image, the
    round-trip limit and the table of the fold circle's image.
    """
    rows, curves = [], []
    azimuths = np.linspace(-math.pi, math.pi, OUTSIDE_AZIMUTHS + 1)
    phi = np.linspace(0.0, 2 * math.pi, _OUTSIDE_SAMPLES, endpoint=False)
    for cam in _plain_cameras(camera):
        rc = cam.fold_radius
        if cam._terms.radial_only:  # a circle (the NumPy path's test: r < _radial_image)
            curves.append(np.full(azimuths.shape, cam._radial_image))
        else:
            with np.errstate(all="ignore"):
                x, y, *_ = cam._distort(rc * np.cos(phi), rc * np.sin(phi), jacobian=False)
            azimuth = np.unwrap(np.arctan2(y, x))
            curve = np.interp(azimuths, azimuth, np.hypot(x, y), period=2 * math.pi)
            curves.append(curve * (1.0 + _OUTSIDE_MARGIN))
        limit = ROUND_TRIP_PIXELS / max(cam.fx, cam.fy)
        rows.append((rc, cam._radial_limit, cam._radial_image, limit))
    table = np.asarray(rows, dtype=np.float64)
    xp, dtype, device = camera.xp, camera.dtype, camera.device
    shape = (len(rows), 1) if camera.batch_shape else ()
    fold, radial_limit, radial_image, residual = (
        xp.asarray(np.reshape(table[:, k], shape), dtype=dtype, device=device)
        for k in range(table.shape[1])
    )
    outside = np.stack(curves) if camera.batch_shape else curves[0]
    outside = xp.asarray(outside, dtype=dtype, device=device)
    return Domain(fold, radial_limit, radial_image, residual, outside)


def _device(x: Array) -> Any:
    return getattr(x, "device", None)


def inside_fold_image(tx: Array, ty: Array, tr: Array, outside: Array) -> Array:
    """Points inside the fold image: ``tr`` below the table's radius at their azimuth."""
    xp = namespace(tx, ty, outside)
    k = OUTSIDE_AZIMUTHS
    t = (xp.atan2(ty, tx) + math.pi) * (k / (2 * math.pi))
    j = xp.astype(xp.clip(xp.floor(t), 0, k - 1), xp.int64)
    w = t - xp.astype(j, t.dtype)
    if outside.ndim == 2:  # a batch: one table per camera, flattened
        b = outside.shape[0]
        j = xp.broadcast_to(j, (b, *j.shape[1:]))
        offsets = xp.reshape(xp.arange(b, device=_device(j)), (b, 1))
        j = j + (k + 1) * offsets
        w = xp.broadcast_to(w, j.shape)
    flat = xp.reshape(outside, (-1,))
    lo = xp.reshape(xp.take(flat, xp.reshape(j, (-1,))), j.shape)
    hi = xp.reshape(xp.take(flat, xp.reshape(j + 1, (-1,))), j.shape)
    out: Array = tr < lo + w * (hi - lo)
    return out


def _radial_inverse(terms: Distortion, target: Array, limit: Any) -> Array:
    """``u ∈ [0, limit]`` with ``u P(u²) ≈ target``: ``FIRST_GUESS_STEPS`` safeguarded steps.

    Newton's steps inside the bracket ``[lo, hi]`` of the root (``u P − target`` changes
    sign there), bisection where a step leaves it. A first guess only: the 2-D iteration
    refines it.
    """
    xp = namespace(target)
    lo = xp.zeros_like(target)
    hi = (
        xp.broadcast_to(xp.asarray(limit, dtype=target.dtype), target.shape)
        if is_array(limit)
        else lo + limit
    )
    p, _ = terms.radial(target * target)
    u = target / xp.where(p != 0, p, 1.0)
    u = xp.where(xp.isfinite(u) & (u > lo) & (u < hi), u, 0.5 * hi)
    for _ in range(FIRST_GUESS_STEPS):
        p, dp = terms.radial(u * u)
        e = u * p - target
        lo = xp.where(e < 0, u, lo)
        hi = xp.where(e > 0, u, hi)
        slope = p + 2.0 * u * u * dp
        new = u - e / xp.where(slope != 0, slope, 1.0)
        u = xp.where(xp.isfinite(new) & (new > lo) & (new < hi), new, 0.5 * (lo + hi))
    return u


def _first_guess(terms: Distortion, tx: Array, ty: Array, domain: Domain) -> tuple[Array, Array]:
    """Undistorted points from the radial inverse of the distorted radius (``_radial_inverse``).

    When the tangential and prism terms act on the radial image, fixed-point steps undo
    them first (``y = m − (T + S)(y)``: a contraction for realistic terms).
    """
    xp = namespace(tx, ty)
    bx, by = tx, ty
    if terms.after_radial:
        for _ in range(FIXED_POINT_STEPS):
            dx, dy = terms.distort_directional(bx, by)
            bx, by = tx - dx, ty - dy
        good = xp.isfinite(bx) & xp.isfinite(by)
        bx, by = xp.where(good, bx, tx), xp.where(good, by, ty)
    r = norm2(bx, by)
    target = xp.minimum(r, _INSIDE_RADIAL_IMAGE * domain.radial_image)
    u = _radial_inverse(terms, target, domain.radial_limit)
    k = ratio(u, r, 1.0)
    return k * bx, k * by


@dataclasses.dataclass
class _State:
    """The iterates, the smallest residual so far and the steps since it (detached)."""

    ux: Array
    uy: Array
    best: Array
    stalled: Array

    def taken(self, take: Any) -> _State:
        return _State(take(self.ux), take(self.uy), take(self.best), take(self.stalled))


def _iterate(
    fixed: Distortion,
    tx: Array,
    ty: Array,
    converged: Array,
    fold: Any,
    done: Array,
    state: _State,
    first: int,
) -> tuple[Array, ...]:
    """Newton iterations ``first, …`` from ``state``; points frozen once ``done``.

    Returns the final points, and the residual, the Jacobian determinant, the Jacobian
    ``j11, j12, j21, j22`` and the residual's components ``ex, ey`` there. When no
    more than ``1/COMPACT`` of the points are left, they go on alone: gathered (integer
    indices of the detached values) into arrays of their own, iterated by this function,
    and gathered back into place (``_gathered_back``) — the same steps on fewer points.
    """
    xp = namespace(tx, ty, state.ux)
    ux, uy, best, stalled = state.ux, state.uy, state.best, state.stalled
    last: tuple[Array, ...] = ()
    for it in range(first, PLANAR_ITERATIONS):
        if last:
            left = ~done
            count = int(xp.sum(xp.astype(left, xp.int32)))
            size = math.prod(left.shape)
            if size >= COMPACT_MIN and count * COMPACT <= size:
                state = _State(ux, uy, best, stalled)
                return _compacted(fixed, tx, ty, converged, fold, left, state, it, last)
        dx, dy, j11, j12, j21, j22 = fixed.distort(ux, uy, jacobian=True)
        ex, ey = dx - tx, dy - ty
        err = xp.maximum(xp.abs(ex), xp.abs(ey))
        det = j11 * j22 - j12 * j21
        last = (err, det, j11, j12, j21, j22, ex, ey)
        finished = err <= converged
        if it >= NEWTON:
            stalled = xp.where(err < (1.0 - STALL_PROGRESS) * best, 0, stalled + 1)
            finished = finished | (stalled >= STALL_STEPS)
        best = xp.minimum(best, err)
        done = done | finished
        if it == PLANAR_ITERATIONS - 1 or bool(xp.all(done)):
            break
        inv = 1.0 / xp.where(det != 0, det, float("inf"))  # a zero step where det = 0
        step_x = (j22 * ex - j12 * ey) * inv
        step_y = (j11 * ey - j21 * ex) * inv
        nx, ny = trust_step(ux, uy, step_x, step_y, fold, it >= NEWTON)
        ux, uy = xp.where(done, ux, nx), xp.where(done, uy, ny)
    return (ux, uy, *last)


def _compacted(
    fixed: Distortion,
    tx: Array,
    ty: Array,
    converged: Array,
    fold: Any,
    left: Array,
    state: _State,
    first: int,
    last: tuple[Array, ...],
) -> tuple[Array, ...]:
    """``_iterate`` of the points ``left`` alone, their results gathered back into place."""
    xp = namespace(tx, ty, left)
    shape = tuple(int(n) for n in left.shape)
    flat_left = xp.reshape(left, (-1,))
    (index,) = xp.nonzero(flat_left)

    def take(a: Any) -> Any:
        if not is_array(a):
            return a
        return xp.take(xp.reshape(xp.broadcast_to(a, shape), (-1,)), index)

    sub = fixed.with_coefficients(take)
    none = xp.zeros(index.shape, dtype=xp.bool, device=_device(index))
    out = _iterate(
        sub, take(tx), take(ty), take(converged), take(fold), none, state.taken(take), first
    )
    # position → its rank among the points left (a gather: no scatter in the array API)
    rank = xp.cumulative_sum(xp.astype(flat_left, xp.int64)) - 1
    rank = xp.where(flat_left, rank, 0)
    full = (state.ux, state.uy, *last)
    return tuple(
        xp.where(left, xp.reshape(xp.take(o, rank), shape), xp.broadcast_to(f, shape))
        for o, f in zip(out, full, strict=True)
    )


def undistort_any(
    terms: Distortion, xd: Array, yd: Array, domain: Domain
) -> tuple[Array, Array, Array]:
    """Undistorted points ``u`` with ``D(u) = (xd, yd)``, and where they are valid.

    Parameters
    ----------
    terms : Distortion
        The map, its coefficients numbers or arrays broadcasting against the points.
    xd, yd : array
        Distorted normalised points (any shape broadcasting with the coefficients).
    domain : Domain
        The host decisions of each camera.

    Returns
    -------
    ux, uy : array
        The undistorted points (0 where not valid); differentiable in the coefficients
        and the points by the final attached Newton step (module docstring).
    valid : array of bool
        Converged to within ``max(domain.residual, TOLERANCE_ULPS·ε·|m|)``, inside the
        fold's disc, with ``det ∂D/∂u > 0``.
    """
    xp = namespace(xd, yd)
    fixed = terms.detached()
    tx, ty = detach(xd), detach(yd)
    tol = TOLERANCE_ULPS * float(xp.finfo(tx.dtype).eps)
    tr = norm2(tx, ty)
    finite = xp.isfinite(tr)
    tx, ty = xp.where(finite, tx, 0.0), xp.where(finite, ty, 0.0)
    tr = xp.where(finite, tr, 0.0)
    # the others: done from the start. Every point inside the fold image's inscribed circle
    # (the common case: no fold near the image) needs no look-up: the same result.
    inscribed = xp.min(domain.outside, axis=-1, keepdims=True)
    if bool(xp.all(tr < inscribed)):
        candidate = finite
    else:
        candidate = finite & inside_fold_image(tx, ty, tr, domain.outside)
    ux, uy = _first_guess(fixed, tx, ty, domain)
    ux, uy = xp.where(candidate, ux, 0.0), xp.where(candidate, uy, 0.0)
    converged = tol * tr
    state = _State(
        ux,
        uy,
        xp.full_like(tr, float("inf")),
        xp.zeros(tr.shape, dtype=xp.int32, device=_device(tr)),
    )
    ux, uy, err, det, j11, j12, j21, j22, ex, ey = _iterate(
        fixed, tx, ty, converged, domain.fold, ~candidate, state, 0
    )
    fold = domain.fold
    good = accepted(err, domain.residual, tr, ux, uy, (j11, j12, j21, j22))
    valid = candidate & good & (det > 0) & (ux * ux + uy * uy < fold * fold)
    # A point stops once within TOLERANCE_ULPS of its target; one more Newton step, from
    # the residual and Jacobian already there, takes it to rounding (quadratic
    # convergence). In float32 the 64-ulp stop alone left pixels up to 1e-4 px off, and
    # 1.7e-4 rad in the up vector of a lens whose radial map is nearly stationary in the
    # image (the field turns by radians per pixel there).
    inv = 1.0 / xp.where(valid, det, 1.0)
    ux = xp.where(valid, ux - (j22 * ex - j12 * ey) * inv, 0.0)
    uy = xp.where(valid, uy - (j11 * ey - j21 * ex) * inv, 0.0)
    coefficients = (*terms.numerator, *terms.denominator, terms.p1, terms.p2, *terms.s)
    if not any(requires_grad(v) for v in (xd, yd, *coefficients)):
        return ux, uy, valid
    # One attached Newton step from the solution: the implicit derivative.
    dx, dy, j11, j12, j21, j22 = terms.distort(ux, uy, jacobian=True)
    ex, ey = xp.where(valid, dx - xd, 0.0), xp.where(valid, dy - yd, 0.0)
    inv = 1.0 / xp.where(valid, j11 * j22 - j12 * j21, 1.0)
    ux = ux - xp.where(valid, (j22 * ex - j12 * ey) * inv, 0.0)
    uy = uy - xp.where(valid, (j11 * ey - j21 * ex) * inv, 0.0)
    return ux, uy, valid
