"""The distortion models' NumPy inversion: Newton's method on the undistorted plane.

[`undistort`][pfields.cameras._distortion_solve.undistort] is the NumPy fast path of
``_undistort.undistort_any`` (the same iteration and validity) for a plain
[`DistortionLens`][pfields.cameras._distortion_lens.DistortionLens]: Newton's method with
the analytic 2×2 Jacobian from the radial inverse along each point's direction
([`first_guess`][pfields.cameras._distortion_solve.first_guess], or a caller's guesses),
the converged points leaving the iteration. Its users: the lens' unprojection, the coarse
grid of a field's first guesses (``_distortion_field.coarse_guess``) and the field's
pixels that the float32 path leaves to float64 (``_distortion_field``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._base import Array, BoolArray
from ._math import ratio
from ._undistort import (
    FIXED_POINT_STEPS,
    NEWTON,
    PLANAR_ITERATIONS,
    ROUND_TRIP_PIXELS,
    STALL_PROGRESS,
    STALL_STEPS,
    TOLERANCE_ULPS,
    accepted,
    inside_fold_image,
    trust_step,
)

__all__ = ["COARSE_INSIDE", "TABLE_MIN", "TOLERANCE", "first_guess", "hermite", "undistort"]

#: Guesses other than the radial one are used only inside this fraction of the fold's
#: radius (near the fold the iteration starts where the generic route's does).
COARSE_INSIDE = 0.8
#: Radii from which Newton's first guess is a lookup in a table of the radial inverse.
TABLE_MIN = 4096
#: Relative residual of a converged inversion (rounding level of ``u P(u²)``).
TOLERANCE = TOLERANCE_ULPS * float(np.finfo(np.float64).eps)
#: The converged points leave the iteration once they are this fraction of those iterated
#: (a gather of its arrays against the passes of every later step) ...
LEAVE_OUT = 0.25
#: ... and the points not tried (beyond the fold's image) from the start when they are at
#: least this fraction (else they finish in its first step, at no gather).
NOT_TRIED_OUT = 1.0 / 16


def _radius(x: Array, y: Array) -> Array:
    """``√(x² + y²)`` (normalised points: no overflow; ``np.hypot`` costs 25 times more)."""
    out: Array = np.sqrt(x * x + y * y)
    return out


def undistort(
    lens: Any, xd: Array, yd: Array, start: tuple[Array, Array] | None = None
) -> tuple[Array, Array, BoolArray, tuple[Array, Array, Array, Array]]:
    """Undistorted points of the distorted ``(xd, yd)``, where valid, and ``∂D/∂m`` there.

    The NumPy fast path of ``_undistort.undistort_any`` (the same iteration and
    validity): Newton's method with the analytic Jacobian from the radial inverse along
    the pixel's direction; points still unconverged after ``NEWTON`` steps continue in
    the trust region (``trust_step``). Points beyond the image of the fold circle are
    not tried, and converged points leave the iteration (once they are a quarter, or all).
    ``start``: first guesses of the points (NaN: none; then the radial one).
    """
    rc = lens.fold_radius
    shape = xd.shape
    bx, by = xd.ravel(), yd.ravel()
    r = _radius(bx, by)
    candidate = np.isfinite(r)
    beyond = np.flatnonzero(candidate & (r >= lens._fold_image))
    if beyond.size:
        # the generic route's table of the fold circle's image (``Domain.outside``)
        candidate[beyond] = inside_fold_image(
            bx[beyond], by[beyond], r[beyond], lens._domain.outside
        )
    # ``idx``: the output position of each point iterated; None while they are all the
    # points in order (the non-candidates at 0, finished from the start): no gather
    idx: NDArray[np.intp] | None = None
    # x, y, the Jacobian and ok: the full iterates when the first points finish, the
    # later ones scattered into them
    out: list[Array] = []
    every_candidate = bool(candidate.all())
    tried = int(np.count_nonzero(candidate))
    compact = not every_candidate and tried <= (1.0 - NOT_TRIED_OUT) * candidate.size
    if every_candidate:
        tx, ty, tr = bx, by, r
    elif compact:  # many not tried (beyond the fold's image): left out from the start
        idx = np.flatnonzero(candidate)
        tx, ty, tr = bx[idx], by[idx], r[idx]
        out = [np.full(candidate.size, np.nan) for _ in range(6)]
        out.append(np.zeros(candidate.size, dtype=bool))
    else:
        tx, ty = np.where(candidate, bx, 0.0), np.where(candidate, by, 0.0)
        tr = np.where(candidate, r, 0.0)
    if start is None:
        ux, uy = first_guess(lens, tx, ty, tr)
    else:
        ux, uy = (g.ravel() if idx is None else g.ravel()[idx] for g in start)
        radial = np.flatnonzero(~(np.isfinite(ux) & np.isfinite(uy)))
        if radial.size:
            ux, uy = (ux, uy) if compact else (ux.copy(), uy.copy())
            ux[radial], uy[radial] = first_guess(lens, tx[radial], ty[radial], tr[radial])
    if not every_candidate and not compact:
        ux, uy = np.where(candidate, ux, 0.0), np.where(candidate, uy, 0.0)
    residual = ROUND_TRIP_PIXELS / max(lens.fx, lens.fy)
    best = np.full(tr.shape, np.inf)  # the smallest residual so far
    stalled = np.zeros(tr.shape, dtype=np.int8)
    for it in range(PLANAR_ITERATIONS if tried else 0):
        dx, dy, j11, j12, j21, j22 = lens._distort(ux, uy, jacobian=True)
        ex, ey = dx - tx, dy - ty
        err = np.maximum(np.abs(ex), np.abs(ey))
        det = j11 * j22 - j12 * j21
        done = (err <= TOLERANCE * tr) | (it == PLANAR_ITERATIONS - 1)
        if idx is None and not every_candidate:
            done |= ~candidate
        if it >= NEWTON:  # no progress for STALL_STEPS: converged, or beyond the fold
            progress = err < (1.0 - STALL_PROGRESS) * best
            stalled = np.where(progress, 0, stalled + 1).astype(np.int8)
            done |= stalled >= STALL_STEPS
        best = np.minimum(best, err)
        # keep the finished (once they are many, or all), go on with the others (once the
        # iterates are gathered, a step where none finished has nothing to keep)
        every = bool(done.all())
        finished = np.count_nonzero(done)
        many = finished >= LEAVE_OUT * done.size
        if (idx is None or finished) and (it >= NEWTON or every or many):
            good = accepted(err, residual, tr, ux, uy, (j11, j12, j21, j22))
            good &= done & (det > 0) & (ux * ux + uy * uy < rc * rc)
            if idx is None:  # the iterates are the outputs (the others overwritten later)
                if not every_candidate:
                    good &= candidate
                out = [ux, uy, j11, j12, j21, j22, good]
                if every:
                    break
                idx = np.flatnonzero(~done)
                keep: Any = idx
            else:
                where = idx[done]
                for into, value in zip(out, (ux, uy, j11, j12, j21, j22, good), strict=True):
                    into[where] = value[done]
                keep = ~done
                idx = idx[keep]
            tx, ty, tr = tx[keep], ty[keep], tr[keep]
            ux, uy, ex, ey, det = ux[keep], uy[keep], ex[keep], ey[keep], det[keep]
            j11, j12, j21, j22 = j11[keep], j12[keep], j21[keep], j22[keep]
            stalled, best = stalled[keep], best[keep]
            if not idx.size:
                break
        inv = 1.0 / np.where(det != 0, det, np.inf)  # a zero step where det = 0
        step_x = (j22 * ex - j12 * ey) * inv
        step_y = (j11 * ey - j21 * ex) * inv
        ux, uy = trust_step(ux, uy, step_x, step_y, rc, it >= NEWTON)
    if not tried:
        out = [np.full(candidate.size, np.nan) for _ in range(6)]
        out.append(np.zeros(candidate.size, dtype=bool))
    elif not (every_candidate or compact):  # no point tried: NaN
        for a in out[:6]:
            np.copyto(a, np.nan, where=~candidate)
    x, y, j11, j12, j21, j22 = (a.reshape(shape) for a in out[:6])
    ok: BoolArray = np.asarray(out[6], dtype=bool).reshape(shape)
    return x, y, ok, (j11, j12, j21, j22)


def first_guess(lens: Any, x: Array, y: Array, r: Array) -> tuple[Array, Array]:
    """Undistorted points from the radial inverse of the distorted radius.

    (For large arrays from the table of the inverse alone: Newton refines the point.)
    When the tangential and prism terms act on the radial image, fixed-point steps undo
    them first.
    """
    if lens._terms.after_radial:  # y = m_d − (T + S)(y): a contraction, |∂(T+S)| ≪ 1
        bx, by = x, y
        for _ in range(FIXED_POINT_STEPS):
            dx, dy = lens._terms.distort_directional(bx, by)
            bx, by = x - dx, y - dy
        good = np.isfinite(bx) & np.isfinite(by)
        bx, by = np.where(good, bx, x), np.where(good, by, y)
        r = _radius(bx, by)
        x, y = bx, by
    gx, gy = _radially_inverted(lens, x, y, r)
    if lens._terms.after_radial:
        return gx, gy
    # One fixed-point step u P(|u|²) = m − (T + S)(u₀) (a contraction: the terms are
    # small), well inside the fold only (near it the generic route's start is kept).
    dx, dy = lens._terms.distort_directional(gx, gy)
    bx, by = x - dx, y - dy
    nx, ny = _radially_inverted(lens, bx, by, _radius(bx, by))
    inside = COARSE_INSIDE * lens.fold_radius
    use = (gx * gx + gy * gy < inside * inside) & np.isfinite(nx) & np.isfinite(ny)
    return np.where(use, nx, gx), np.where(use, ny, gy)


def _radially_inverted(lens: Any, x: Array, y: Array, r: Array) -> tuple[Array, Array]:
    """The point along ``(x, y)`` whose radial image has radius ``r`` (``|(x, y)|``)."""
    target = np.minimum(r, (1.0 - 1e-9) * lens._radial_image)
    table = lens._inverse_table if r.size >= TABLE_MIN else None
    if table is not None:  # the table alone (Newton refines the 2-D point anyway) ...
        u = np.clip(hermite(table, target), 0.0, lens._radial_limit)
        # ... within its range: beyond the image's corner it would extrapolate (the
        # first guesses of points far outside the image failed there)
        far = np.flatnonzero(~(target * table[0] <= table[1].shape[0]))
        if far.size:
            u[far] = lens._radial_inverse(target[far])[0]
    else:
        u, _, _, _ = lens._radial_inverse(target)
    k = ratio(u, r, 1.0)
    return k * x, k * y


def hermite(table: tuple[float, Array, Array, Array, Array], r: Array) -> Array:
    """The cubic Hermite table of the radial inverse at radii ``r`` (clamped to its range).

    ``table``: ``(nodes per unit radius, c0, c1, c2, c3)`` of each interval's cubic in
    the local coordinate (``DistortionLens._inverse_table``).
    """
    scale, c0, c1, c2, c3 = table
    t = r * scale
    j = np.minimum(t.astype(np.intp), c0.shape[0] - 1)
    t -= j
    out: Array = c3.take(j)
    out *= t
    out += c2.take(j)
    out *= t
    out += c1.take(j)
    out *= t
    out += c0.take(j)
    return out
