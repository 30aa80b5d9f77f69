"""The residuals of a batch of fields and their Jacobian, on the array API (``calibrate_batch``).

[`BatchSpec`][pfields.calibration.batch_residuals.BatchSpec] holds the batched problem:
what is estimated, the grid's observations of every item and their weights, the bounds and
the declared priors' weights. ``residuals`` are those of [`calibrate`][pfields.calibrate]
with the linear loss (the signed up angle and the latitude difference, weighted), then the
priors'; ``jacobian`` is their central difference (one-sided at a bound);
``normal_equations`` gives ``JᵀJ`` and ``Jᵀr`` per item. Split out of ``batched.py``,
which sets the problem up and solves it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import Array, detach, namespace, to_numpy
from ..errors import PFieldsError
from ..fields import perspective_at
from .base import FINITE_DIFFERENCE_STEP
from .problem import INVISIBLE_RESIDUAL, Problem

__all__ = [
    "BatchSpec",
    "batch_cameras",
    "camera_values",
    "device_of",
    "field_residuals",
    "inside_domain",
    "jacobian",
    "normal_equations",
    "prior_rows",
    "put_rows",
    "residuals",
]


@dataclasses.dataclass(frozen=True)
class BatchSpec:
    """The batched problem: what is estimated and the observations of every item."""

    problem: Problem
    pixels: Array  # (N, 2)
    up: Array  # (B, N, 2), invalid observations replaced by (0, -1)
    latitude: Array  # (B, N)
    sqrt_up: Array  # (B, N)
    sqrt_latitude: Array  # (B, N)
    low: Array  # (P,)
    high: Array  # (P,)
    prior_index: tuple[int, ...] = ()  # (K,) the declared priors' places in θ
    prior_mean: Array | None = None  # (K,)
    prior_weight: Array | None = None  # (B, K): √τ_i / σ_k

    def take(self, index: Array) -> BatchSpec:
        """The items ``index`` (an integer array of the namespace) of the batch."""
        xp = namespace(self.up)
        weight = self.prior_weight
        return dataclasses.replace(
            self,
            up=xp.take(self.up, index, axis=0),
            latitude=xp.take(self.latitude, index, axis=0),
            sqrt_up=xp.take(self.sqrt_up, index, axis=0),
            sqrt_latitude=xp.take(self.sqrt_latitude, index, axis=0),
            prior_weight=None if weight is None else xp.take(weight, index, axis=0),
        )

    def detached(self) -> BatchSpec:
        """The same problem with the observations detached from any autograd graph."""
        return dataclasses.replace(
            self,
            up=detach(self.up),
            latitude=detach(self.latitude),
            sqrt_up=detach(self.sqrt_up),
            sqrt_latitude=detach(self.sqrt_latitude),
        )


def device_of(x: Array) -> Any:
    """The device of an array (None for NumPy's)."""
    return getattr(x, "device", None)


def prior_rows(spec: BatchSpec, theta: Array) -> Array | None:
    """The priors' residuals ``(B, K)``, or None without priors."""
    if spec.prior_weight is None or spec.prior_mean is None:
        return None
    xp = namespace(theta)
    values = xp.stack([theta[:, k] for k in spec.prior_index], axis=1)
    rows: Array = spec.prior_weight * (values - spec.prior_mean[None, :])
    return rows


def _normalised(xp: Any, roll: Array, pitch: Array) -> tuple[Array, Array]:
    """``(roll, pitch)`` with the same world up, pitch in ``[−π/2, π/2]`` (``normalise_angles``)."""
    tau = 2.0 * math.pi
    p = xp.remainder(pitch + math.pi, tau) - math.pi  # [−π, π)
    high, low = p > math.pi / 2, p < -math.pi / 2
    flip = high | low
    p = xp.where(high, math.pi - p, xp.where(low, -math.pi - p, p))
    r = xp.where(flip, roll + math.pi, roll)
    r = xp.remainder(r + math.pi, tau) - math.pi  # [−π, π)
    return r, p


def camera_values(problem: Problem, theta: Array) -> dict[str, Array]:
    """The camera values of ``θ (B, P)``: ``(B,)`` arrays (own parameters clipped)."""
    xp = namespace(theta)
    col = {name: theta[:, k] for k, name in enumerate(problem.names)}
    roll, pitch = _normalised(xp, col["roll"], col["pitch"])
    if problem.separate_focals:
        fx, fy = xp.exp(col["log_fx"]), xp.exp(col["log_fy"])
    else:
        fx = fy = xp.exp(col["log_focal"])
    ones = xp.ones_like(roll)
    out = {
        "roll": roll,
        "pitch": pitch,
        "fx": fx,
        "fy": fy,
        "cx": col["cx"] if problem.estimate_cx else problem.cx * ones,
        "cy": col["cy"] if problem.estimate_cy else problem.cy * ones,
    }
    for name in problem.own:
        low, high = problem.parameter(name).domain
        out[name] = xp.clip(col[name], low, high)
    for name, value in problem.fixed.items():
        out[name] = value * ones
    return out


def batch_cameras(problem: Problem, theta: Array) -> Any:
    """The batch camera of ``θ (B, P)``."""
    return problem.camera_of(camera_values(problem, theta))


def residuals(spec: BatchSpec, theta: Array) -> tuple[Array, Array]:
    """Residuals ``(B, 2N + K)`` and which items' ``θ`` lie in the model's domain ``(B,)``.

    The field's ``2N``, then the ``K`` declared priors' (none without them). An item
    outside the domain gets ``INVISIBLE_RESIDUAL`` at every weighted pixel.
    """
    r, inside = field_residuals(spec, theta)
    prior = prior_rows(spec, theta)
    if prior is None:
        return r, inside
    return namespace(r).concat([r, prior], axis=1), inside


def field_residuals(spec: BatchSpec, theta: Array) -> tuple[Array, Array]:
    """The field's residuals ``(B, 2N)`` and which items lie in the domain ``(B,)``."""
    xp = namespace(theta, spec.up)
    device = device_of(theta)
    try:
        camera = batch_cameras(spec.problem, theta)
    except (PFieldsError, ArithmeticError):
        inside = inside_domain(spec.problem, theta)
        blind = xp.concat([spec.sqrt_up, spec.sqrt_latitude], axis=1) * INVISIBLE_RESIDUAL
        good = np.flatnonzero(inside)
        if good.size and not all(inside):
            pick = xp.asarray(good, device=device)
            part, _ = field_residuals(spec.take(pick), xp.take(theta, pick, axis=0))
            blind = put_rows(xp, blind, good, part)
        return blind, xp.asarray(inside, device=device)
    field = perspective_at(camera, spec.pixels[None, ...])
    valid = field.valid
    down = xp.asarray([0.0, -1.0], dtype=xp.float64, device=device_of(theta))
    up = xp.where(valid[..., None], xp.astype(field.up, xp.float64), down)
    lat = xp.where(valid, xp.astype(field.latitude, xp.float64), 0.0)
    obs = spec.up
    cross = obs[..., 0] * up[..., 1] - obs[..., 1] * up[..., 0]
    dot = obs[..., 0] * up[..., 0] + obs[..., 1] * up[..., 1]
    e_up = xp.where(valid, xp.atan2(cross, dot), INVISIBLE_RESIDUAL)
    e_lat = xp.where(valid, lat - spec.latitude, INVISIBLE_RESIDUAL)
    r = xp.concat([spec.sqrt_up * e_up, spec.sqrt_latitude * e_lat], axis=1)
    return r, xp.ones((theta.shape[0],), dtype=xp.bool, device=device)


def inside_domain(problem: Problem, theta: Array) -> list[bool]:
    """Per item: ``θ`` makes a camera of the model (checked on the host, item by item)."""
    host = to_numpy(detach(theta))
    out = []
    for row in host:
        if not np.isfinite(row).all():
            out.append(False)
            continue
        try:
            problem.camera(row)
        except (PFieldsError, ArithmeticError, ValueError):
            out.append(False)
        else:
            out.append(True)
    return out


def put_rows(xp: Any, into: Array, index: NDArray[np.intp], values: Array) -> Array:
    """``into`` with rows ``index`` replaced by ``values`` (no in-place write)."""
    rows = np.full(into.shape[0], -1, dtype=np.int64)
    rows[index] = np.arange(index.size)
    device = device_of(into)
    pick = xp.asarray(np.maximum(rows, 0), device=device)
    taken = xp.take(values, pick, axis=0)
    mask = xp.asarray(rows >= 0, device=device)
    shape = (into.shape[0],) + (1,) * (len(into.shape) - 1)
    return xp.where(xp.reshape(mask, shape), taken, into)


def jacobian(spec: BatchSpec, theta: Array, r0: Array) -> Array:
    """Central-difference Jacobian ``(B, 2N, P)``; one-sided (second order) at a bound."""
    xp = namespace(theta)
    columns = []
    for k in range(theta.shape[1]):
        value = theta[:, k]
        h = FINITE_DIFFERENCE_STEP * xp.maximum(xp.abs(value), 1.0)
        upper = value + 2.0 * h > spec.high[k]
        lower = value - h < spec.low[k]
        a = xp.where(upper, -1.0, 1.0)  # the two points: θ + a·h and θ + b·h
        b = xp.where(upper, -2.0, xp.where(lower, 2.0, -1.0))
        unit = xp.asarray(np.eye(theta.shape[1])[k], dtype=xp.float64, device=device_of(theta))
        fa, _ = residuals(spec, theta + (a * h)[:, None] * unit)
        fb, _ = residuals(spec, theta + (b * h)[:, None] * unit)
        one_sided = upper | lower
        sign = xp.where(upper, -1.0, 1.0)
        central = (fa - fb) / (2.0 * h)[:, None]
        side = sign[:, None] * (-3.0 * r0 + 4.0 * fa - fb) / (2.0 * h)[:, None]
        columns.append(xp.where(one_sided[:, None], side, central))
    return xp.stack(columns, axis=-1)


def normal_equations(jac: Array, r: Array) -> tuple[Array, Array]:
    """``JᵀJ (B, P, P)`` and ``Jᵀr (B, P)``."""
    xp = namespace(jac)
    jt = xp.permute_dims(jac, (0, 2, 1))
    return jt @ jac, (jt @ r[..., None])[..., 0]
