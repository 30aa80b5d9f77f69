"""Unprojection warm-started from the last rays: Newton's method in the distortion's plane.

A fit's residuals unproject every sample at each parameter vector. For the distortion
family the model's own unprojection first decides its domain on the host (the fold: a
search per set of coefficients); between nearby parameter vectors the last rays are a
start one or two Newton steps from the answer (``warm_rays``), and the fine grid of a
coarse-to-fine fit starts from the coarse grid's rays (``seed_warm``).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from ..cameras import IntrinsicCamera
from .problem import Samples

__all__ = ["WARM_FREE_STEPS", "WARM_STEPS", "WARM_TOLERANCE", "seed_warm", "warm_rays"]

Vec = tuple[Any, Any, Any]


#: Newton steps of a warm-started unprojection (from rays of nearby parameters, or of
#: neighbouring samples: ``seed_warm``). The fine grid seeded from a start grid's lattice
#: takes up to 7 at the rim of a thin-prism fisheye (its steps from a neighbour 15 px away
#: converge only linearly at first); the loop ends at convergence, so a larger cap costs
#: only where the alternative is the model's own unprojection.
WARM_STEPS = 10
#: A warm-started unprojection must reproduce the pixel to this, in the plane's units.
WARM_TOLERANCE = 1e-12
#: A trial's warm unprojection (``partial``) stops iterating a sample whose residual does not
#: fall from one step to the next after this many steps: Newton's method from the last
#: rays, an LM step away, converges by then (quadratically, or at least monotonically);
#: one whose residual grows or stalls has crossed a fold of the distortion (beyond which
#: the model sees nothing) or oscillates about it, and would take every remaining step
#: (each a kernel call's fixed cost) to end unconverged. It counts as unseen: the trial's
#: residuals stay an upper bound of the exact ones. A ranking's seeded iteration
#: (``seeded``, from ``u = m``) gives up at once on such a sample (None: the model's own
#: unprojection, as at the end of the steps, so the residuals are the same). The exact
#: evaluations from the last rays (and the fine grid's seeded from a neighbour's) never
#: give up early: their fallback, the model's own unprojection of every sample, costs more
#: than the steps.
WARM_FREE_STEPS = 3


def warm_rays(
    camera: IntrinsicCamera,
    samples: Samples,
    model: type[IntrinsicCamera],
    *,
    seeded: bool = False,
    partial: bool = False,
) -> tuple[Vec, Any] | None:
    """The rays of the samples by Newton's method in the plane from the last rays, or None.

    For the distortion family (``_to_plane``, ``_distort``, ``_from_plane``), whose own
    unprojection first decides its domain on the host (the fold of the distortion: a
    search per set of coefficients, costlier than a whole evaluation): the last rays of the
    samples for this model where every sample had one (an LM step or two away: a rejected
    trial that lost samples keeps the accepted point's) are mapped to the plane and refined by
    ``u ← u − J_D(u)⁻¹ (D(u) − m)``: at most ``WARM_STEPS`` steps, each sample's ending
    with the step after it is within ``WARM_TOLERANCE`` (which takes it to rounding; the
    samples that converged leave the iteration). Used only
    when every sample was valid there and every one converges with the distortion's
    orientation kept (``det J_D > 0``: no fold crossed); else None (the model's own
    unprojection). ``seeded``: without such rays, Newton starts from ``u = m`` (the
    distortion taken for the identity) — for ranking starts only (``implicit_residuals``'s
    ``score``), whose rays are not kept. ``partial``: when some samples do not converge,
    the rays with the mask of those that did (the others' rays are not usable) instead of
    None — for a solver's trial, which may count the others as unseen
    (``implicit_residuals``'s ``trial``); a sample whose residual stops falling after
    ``WARM_FREE_STEPS`` steps then leaves the iteration unconverged (and a ``seeded``
    iteration without last rays ends with None at once).
    """
    to_plane = getattr(camera, "_to_plane", None)
    distort = getattr(camera, "_distort", None)
    from_plane = getattr(camera, "_from_plane", None)
    if to_plane is None or distort is None or from_plane is None:
        return None
    mx = (samples.x - camera.cx) / camera.fx
    my = (samples.y - camera.cy) / camera.fy
    last = samples.warm.get(model)
    guessed = False  # Newton from the undistorted guess (``seeded``), not from last rays
    if last is not None and bool(np.all(cast(tuple[Vec, Any], last)[1])):
        ux, uy, front = to_plane(*cast(tuple[Vec, Any], last)[0])
    elif seeded:
        ux, uy, front = mx, my, np.ones(mx.shape, dtype=bool)
        guessed = True
    else:
        return None
    tolerance = WARM_TOLERANCE * (1.0 + np.hypot(mx, my))
    if not (partial or bool(np.all(front))):
        return None
    ux, uy = np.array(ux, dtype=np.float64), np.array(uy, dtype=np.float64)
    ok = np.zeros(ux.shape, dtype=bool)
    active = np.arange(ux.shape[0])  # the samples still iterated (a sample leaves the set
    # one step after it first meets the tolerance: to rounding, as Newton is quadratic)
    # a trial's or a ranking's iteration gives up on a stalled sample (``WARM_FREE_STEPS``)
    stalls = partial or guessed
    previous = np.full(ux.shape, np.inf)  # each active sample's last residual
    for step in range(WARM_STEPS + 1):
        u, v = ux[active], uy[active]
        xd, yd, j11, j12, j21, j22 = distort(u, v, jacobian=True)
        det = j11 * j22 - j12 * j21
        rx, ry = xd - mx[active], yd - my[active]
        size = np.hypot(rx, ry)
        met = front[active] & (det > 0) & (size <= tolerance[active])
        inv = 1.0 / np.where(det != 0, det, 1.0)
        ux[active] = u - (j22 * rx - j12 * ry) * inv
        uy[active] = v - (j11 * ry - j21 * rx) * inv
        ok[active] = met
        keep = ~met
        if stalls:  # a sample whose residual stopped falling: not converging from here
            if step >= WARM_FREE_STEPS:
                stalled = size >= previous[active]
                if not partial and bool(np.any(stalled)):
                    return None
                keep &= ~stalled
            previous[active] = size
        active = active[keep]
        if not active.size:
            break
    if active.size and not partial:
        return None
    return from_plane(ux, uy), ok


def seed_warm(coarse: Samples, fine: Samples, model: type[IntrinsicCamera]) -> None:
    """Start ``fine``'s next warm unprojection from the last rays of ``coarse``.

    ``coarse`` is a thinning of ``fine`` on a regular lattice (``samples.thin_grid``); each
    fine sample takes the ray of the nearest lattice point (or of a neighbour of it where
    that point has no sample: the rim of a fisheye's image circle), so that the fine grid's
    first evaluation, at the coarse solution, is Newton's method from a neighbour's ray
    (``warm_rays``) instead of the model's own unprojection and its domain search.
    Nothing is seeded when the coarse rays are not all valid or no neighbour has a sample
    (the model's own route then).
    """
    last = coarse.warm.get(model)
    if last is None or model in fine.warm or coarse.grid is None or coarse.grid_shape is None:
        return
    s, valid = cast(tuple[Vec, Any], last)
    if not (bool(np.all(valid)) and coarse.count):
        return
    step = float(coarse.stride)
    rows, cols = coarse.grid[:, 0], coarse.grid[:, 1]
    x0 = float(coarse.x[0]) - step * float(cols[0])
    y0 = float(coarse.y[0]) - step * float(rows[0])
    table = np.full(coarse.grid_shape, -1, dtype=np.intp)
    table[rows, cols] = np.arange(coarse.count)
    rows_n, cols_n = coarse.grid_shape
    col = np.rint((fine.x - x0) / step).astype(np.intp)
    row = np.rint((fine.y - y0) / step).astype(np.intp)
    nearest = np.full(fine.count, -1, dtype=np.intp)
    # the nearest lattice point, else a neighbour (a lattice point outside the usable pixels)
    for dr, dc in ((0, 0), (0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1)):
        missing = nearest < 0
        if not missing.any():
            break
        r = np.clip(row + dr, 0, rows_n - 1)
        c = np.clip(col + dc, 0, cols_n - 1)
        nearest = np.where(missing, table[r, c], nearest)
    if bool(np.any(nearest < 0)):
        return
    fine.warm[model] = ((s[0][nearest], s[1][nearest], s[2][nearest]), valid[nearest])
