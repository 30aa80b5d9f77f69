"""Starting points for any model with focal lengths and a principal point.

Two families, both scored by the caller with the model's own residuals:

- the best closed-form pinhole start (``pinhole_candidates``),
  for every combination of the model's own start values (first their defaults, the
  model's special case; then a one-dimensional search over the values of its main term,
  ``Parameter.start_values``), its focal scaled so that the model and the pinhole agree
  near the optical axis;
- only when none of those fits the field (RMS residual above ``GOOD_START`` rad, e.g.
  a fisheye beyond the pinhole's reach): a grid of vertical fields of view. For each,
  the rays of the samples are known and ``sin φ = r·a`` is linear in the world up ``a``
  (weighted least squares), as for the equirectangular model; the best few are kept.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import itertools
import math

import numpy as np

from ..cameras import IntrinsicCamera, Pinhole
from ..errors import InvalidInputError
from .base import log_focal_shift
from .initial import GRID_SAMPLES, TRUNCATE, VFOV_GRID, angles, pinhole_candidates, thin
from .pinhole import pinhole_residuals
from .problem import F64, Problem, Samples, robust_cost

__all__ = ["GOOD_START", "MAX_START_COMBINATIONS", "central_scale", "generic_candidates"]

#: At most this many combinations of the own parameters' start values are tried.
MAX_START_COMBINATIONS = 64
#: A pinhole-mapped start whose residuals' RMS is below this (radians) is in the basin of
#: the solution: the grid of fields of view is not searched.
GOOD_START = 0.1
#: Angle (radians) off the axis at which the model's central scale is measured.
_CENTRAL_ANGLE = 1e-4


def central_scale(model: type[IntrinsicCamera], parameters: dict[str, float]) -> float:
    """``ρ(θ)/θ`` near the axis for a unit focal: 1 for the pinhole, ``1/(1 + ξ)`` unified.

    A function of the model and its own parameters alone (the start values, mostly the
    same from call to call): kept for the last ``_KEPT`` of them.
    """
    return _central_scale(model, tuple(sorted(parameters.items())))


#: ``central_scale`` keeps this many (model, parameters) values.
_KEPT = 256


@functools.lru_cache(maxsize=_KEPT)
def _central_scale(
    model: type[IntrinsicCamera], parameters: tuple[tuple[str, float], ...]
) -> float:
    rho = model._unit_radius(_CENTRAL_ANGLE, dict(parameters)) / _CENTRAL_ANGLE
    return 1.0 if math.isnan(rho) else rho


def _own_combinations(problem: Problem) -> list[dict[str, float]]:
    """The own parameters' start values: their defaults first, then combinations of starts.

    The defaults are the model's special case (the pinhole for the double sphere at
    ``ξ = α = 0``, the FOV model at ``ω = 0``, ...): from there a field of the special case
    is fitted exactly at once, where starting beside it leaves the solver crawling along the
    valley in which the model's parameters trade off to first order.
    """
    defaults = tuple(problem.parameter(n).default for n in problem.own)
    values = [problem.parameter(n).start_values for n in problem.own]
    combos = [defaults]
    for c in itertools.product(*values):
        if len(combos) == MAX_START_COMBINATIONS:
            break
        if c != defaults:
            combos.append(c)
    return [dict(zip(problem.own, c, strict=True)) for c in combos]


def _pinhole_mapped(problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
    pinhole = dataclasses.replace(problem, model=Pinhole, own=(), fixed={})
    starts = pinhole_candidates(pinhole, samples)
    if not starts:
        return []
    costs = [robust_cost(pinhole_residuals(pinhole, samples, t)[0], loss, scale) for t in starts]
    start = starts[int(np.argmin(costs))]
    out = []
    for own in _own_combinations(problem):
        theta = np.concatenate([start, [own[n] for n in problem.own]])
        ratio = central_scale(problem.model, {**problem.fixed, **own})
        log_focal_shift(theta, problem, -math.log(ratio))
        out.append(theta)
    return out


def _vfov_grid(problem: Problem, samples: Samples) -> list[F64]:
    """The best few starts of a grid of vertical fields of view (module docstring).

    One camera of unit focal (the model's ``_unit``) gives every grid value's focal (the
    ray ``vfov / 2`` off the axis lands ``ρ`` from the principal point: ``f = (H/2)/ρ``)
    and the rays of the samples for all of them, in one projection and one unprojection
    of the normalised pixels ``(x − cx)/f``; ``a`` of each is one small weighted
    least-squares solve.
    """
    idx = thin(samples, GRID_SAMPLES)
    xy, lat, w = samples.xy[idx], samples.latitude[idx], samples.weight[idx]
    own = {n: problem.parameter(n).start_values[0] for n in problem.own}
    parameters = {**problem.fixed, **own}
    limit = problem.model.max_vfov(parameters)
    grid = VFOV_GRID[limit > VFOV_GRID]
    try:
        unit = problem.model._unit(**parameters)
    except InvalidInputError:
        return []
    with np.errstate(all="ignore"):
        half = grid / 2.0
        _, rho, seen = unit._project_c(np.zeros_like(half), np.sin(half), np.cos(half))
        rho = np.asarray(rho, dtype=np.float64)
        seen = np.asarray(seen) & np.isfinite(rho) & (rho > 0)
        focal = (problem.height / 2.0) / rho[seen]
        if not focal.size:
            return []
        mx = (xy[:, 0] - problem.cx) / focal[:, None]
        my = (xy[:, 1] - problem.cy) / focal[:, None]
        rx, ry, rz, valid = unit._unproject_c(mx.ravel(), my.ravel())
        r = np.stack([rx, ry, rz], axis=-1).reshape(focal.size, -1, 3)
        valid = np.asarray(valid).reshape(focal.size, -1) & np.isfinite(r).all(axis=-1)
        r = np.where(valid[..., None], r, 0.0)
        weighted = r * np.where(valid, w, 0.0)[..., None]
        normal = np.matmul(weighted.transpose(0, 2, 1), r)  # (G, 3, 3)
        right = np.matmul(weighted.transpose(0, 2, 1), np.sin(lat)[:, None])[..., 0]
        enough = valid.sum(axis=1) >= 3
        a = np.full(right.shape, np.nan)
        try:
            a[enough] = np.linalg.solve(normal[enough], right[enough][..., None])[..., 0]
        except np.linalg.LinAlgError:  # one singular system: each on its own
            for g in np.flatnonzero(enough):
                with contextlib.suppress(np.linalg.LinAlgError):
                    a[g] = np.linalg.solve(normal[g], right[g])
        norm = np.linalg.norm(a, axis=1)
        usable = enough & (norm > 0) & np.isfinite(norm)
        a = a / np.where(usable, norm, 1.0)[:, None]
        along = np.matmul(r, a[..., None])[..., 0]
        error = np.abs(np.arcsin(np.clip(along, -1, 1)) - lat)
        truncated = np.where(valid, np.minimum(error, TRUNCATE), 0.0)
        cost = truncated.sum(axis=1) / np.maximum(valid.sum(axis=1), 1)
    order = [int(g) for g in np.argsort(cost, kind="stable") if usable[g]][:3]
    scored: list[tuple[float, F64]] = []
    for k in order:
        f = float(focal[k])
        roll, pitch = angles(a[k])
        theta = problem.pack(roll, pitch, f, f, problem.cx, problem.cy, **own)
        scored.append((float(cost[k]), theta))
    return [theta for _, theta in scored[:3]]


def generic_candidates(problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
    """Starting points for any model (see the module docstring)."""
    from .implicit import implicit_residuals

    mapped = _pinhole_mapped(problem, samples, loss, scale)
    with np.errstate(all="ignore"):
        for theta in mapped:
            r = implicit_residuals(problem, samples, theta, score=True)[0]
            rms = math.sqrt(float(r @ r) / max(1, r.shape[0]))
            if rms < GOOD_START:
                return mapped
    return mapped + _vfov_grid(problem, samples)
