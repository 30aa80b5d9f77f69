"""Calibration of a batch of fields at once, on their array library, differentiably.

[`calibrate_batch`][pfields.calibration.batched.calibrate_batch] fits one camera model to
``B`` fields of one size with a batched Levenberg–Marquardt written once on the array API:
it runs on NumPy and torch (on the fields' device), every item with its own damping, its
own convergence and its own failure. The residuals are those of
[`calibrate`][pfields.calibrate] (``problem.py``) with the linear loss: the signed angle
from the observed to the predicted up vector and the latitude difference at a regular grid
of pixels, each weighted by ``√(2λ)`` and ``√(2(1 − λ))``.

Differentiable: after the solve, one Gauss–Newton step from the detached optimum ``θ*``,

    θ = θ* − (JᵀJ)⁻¹ Jᵀ r(θ*, f)        (``J`` detached, ``r`` attached to the fields ``f``),

leaves ``θ`` unchanged at the optimum and gives ``dθ/df = −(JᵀJ)⁻¹ Jᵀ ∂r/∂f``: the implicit
derivative of the minimiser (exact for fields the model fits exactly; first order in the
residual otherwise, the Gauss–Newton layer of GeoCalib). On torch the returned cameras'
parameters carry that gradient back to the fields.

The priors a model declares for its estimated own parameters (``Parameter.prior``: the
thin-prism fisheyes' ``p1, p2, s1, s3``, mean the default, ``σ`` the declared spread) are
residuals ``√τ_i (θ_k − μ_k) / σ_k`` of each item ``i``, with ``τ_i = Σ r² / (m_i − P)``
the residual variance of the item at its start (``m_i`` weighted residuals; held fixed
during the solve, at least ``MIN_WEIGHT``): the weight that makes a prior count as a
Gaussian prior against independent residuals. On an exact field ``τ`` is ~0 and the
prior has no pull.

Not (yet) here: robust losses, priors given by the call, the sandwich covariance and its
weighting of the priors for correlated residuals; ``calibrate`` has them, item by item.

The start of each item comes from the host: ``initial`` if given, else the NumPy
[`calibrate`][pfields.calibrate] of the item on a coarse grid (``start_pixels``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .._backend import Array, detach, namespace, to_numpy
from ..cameras import Camera, IntrinsicCamera, Pinhole
from ..errors import InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField
from .batch_residuals import (
    BatchSpec,
    batch_cameras,
    device_of,
    jacobian,
    normal_equations,
    put_rows,
    residuals,
)
from .prepare import _check_model, _check_positive_int, _own_parameters
from .priors import MIN_WEIGHT, declared_priors
from .problem import Problem

__all__ = ["BatchCalibration", "calibrate_batch"]

#: Default number of pixels each item's residuals use (a regular grid, as ``calibrate``).
DEFAULT_BATCH_PIXELS = 4096
#: Pixels of the coarse NumPy calibration that starts each item.
DEFAULT_START_PIXELS = 1024
#: An item has converged when a step lowers its cost by less than this fraction ...
COST_TOLERANCE = 1e-12
#: ... or moves no parameter by more than this fraction of ``max(1, |θ|)``.
STEP_TOLERANCE = 1e-12
#: An item whose damping grows past this without a successful step has stalled.
MAX_DAMPING = 1e16
#: Relative ridge of the final Gauss–Newton step's ``JᵀJ`` (keeps it solvable).
RIDGE = 1e-12


@dataclasses.dataclass(frozen=True)
class BatchCalibration:
    """What [`calibrate_batch`][pfields.calibration.batched.calibrate_batch] returns.

    Attributes
    ----------
    camera : Camera
        A batch of ``B`` cameras of the model, its parameters ``(B,)`` arrays in the
        fields' namespace, float64, on their device (differentiable on torch). An item
        that failed keeps its start (see ``converged`` and ``messages``).
    converged : ndarray of bool, shape (B,)
        Which items converged.
    rms : ndarray, shape (B,)
        RMS residual of each item at the solution, radians (NaN for an item with no
        usable pixel).
    iterations : ndarray of int, shape (B,)
        Levenberg–Marquardt iterations each item ran.
    messages : tuple of str
        Per item: ``"converged"`` or why it did not.
    """

    camera: Camera
    converged: NDArray[np.bool_]
    rms: NDArray[np.float64]
    iterations: NDArray[np.intp]
    messages: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.messages)


def calibrate_batch(
    fields: PerspectiveField,
    model: str = Pinhole.model,
    *,
    estimate: Sequence[str] | None = None,
    estimate_principal_point: bool = True,
    separate_focals: bool = False,
    initial: Camera | None = None,
    max_pixels: int = DEFAULT_BATCH_PIXELS,
    start_pixels: int = DEFAULT_START_PIXELS,
    up_weight: float = 0.5,
    max_iterations: int = 100,
    whiten: bool = False,
) -> BatchCalibration:
    """Fit one camera model to each of ``B`` fields, batched, on the fields' library.

    Parameters
    ----------
    fields : PerspectiveField
        A batch: ``up (B, H, W, 2)``, ``latitude (B, H, W)``, ``valid (B, H, W)``, NumPy
        or torch (any device), float32 or float64 (the fit runs in float64).
    model : str, optional
        A model [`calibrate`][pfields.calibrate] fits (default ``"pinhole"``).
    estimate, estimate_principal_point, separate_focals : optional
        What is estimated, as in [`calibrate`][pfields.calibrate] (the same defaults).
    initial : Camera, optional
        A batch of ``B`` cameras of the model (``pfields.stack``) to start from. Default:
        each item's NumPy [`calibrate`][pfields.calibrate] on ``start_pixels`` pixels.
    max_pixels : int, optional
        Pixels (a regular grid, the same for every item) in the residuals (default 4096).
    start_pixels : int, optional
        Pixels of the coarse NumPy start (default 1024).
    up_weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up residuals against the latitude's.
    max_iterations : int, optional
        Levenberg–Marquardt iterations at most (each: one Jacobian by central differences,
        ``2P`` batched evaluations, and one trial step).
    whiten : bool, optional
        Only False: the batched route has no GLS (``calibrate(..., whiten=True)``, whose
        correlation model and imputation are NumPy's); True raises.

    Returns
    -------
    BatchCalibration
        The batch of fitted cameras and, per item, convergence, RMS residual and message.
        One item failing (no valid pixel, a start outside the model's domain, no descent)
        never fails the others.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For a field that is not a batch, an unknown model or option, or an ``initial``
        that is not a batch of ``B`` cameras of the model and the fields' size;
        ``whiten=True``.
    """
    if whiten is not False:
        raise InvalidInputError(
            f"whiten={whiten!r}: the batched route fits by least squares only; the GLS fit "
            "(its residuals' correlation model and imputation are NumPy-only) is "
            "pfields.calibrate(field, whiten=True), one field at a time"
        )
    if not isinstance(fields, PerspectiveField):
        raise InvalidTypeError(f"fields must be a PerspectiveField; got {type(fields).__name__}")
    if len(fields.shape) != 3:
        raise InvalidInputError(
            f"fields must be a batch of shape (B, H, W); got a field of shape {fields.shape} "
            "(use pfields.calibrate for one field)"
        )
    cls = _check_model(model)
    _check_positive_int("max_pixels", max_pixels)
    _check_positive_int("start_pixels", start_pixels)
    _check_positive_int("max_iterations", max_iterations)
    if not (isinstance(up_weight, int | float) and 0.0 <= float(up_weight) <= 1.0):
        raise InvalidInputError(f"up_weight must be a number in [0, 1]; got {up_weight!r}")
    batch, height, width = fields.shape
    own, fixed = _own_parameters(cls, estimate, None)
    problem = Problem.of(
        cls,
        width,
        height,
        separate_focals=separate_focals,
        estimate_principal_point=estimate_principal_point,
        cx=width / 2.0,
        cy=height / 2.0,
        own=own,
        fixed=fixed,
    )
    spec = _observations(fields, problem, max_pixels, float(up_weight))
    xp = namespace(spec.up)
    starts, messages = _starts(
        fields, problem, initial, estimate, start_pixels, float(up_weight), max_iterations
    )
    usable = np.array([m == "" for m in messages])
    counts = to_numpy(xp.sum(xp.astype(detach(spec.sqrt_up) > 0, xp.float64), axis=1))
    for i in np.flatnonzero(counts == 0):
        usable[i], messages[i] = False, "no valid pixel to fit"
    theta = xp.asarray(starts, dtype=xp.float64, device=device_of(spec.up))
    spec = _with_priors(spec, theta)
    iterations = np.zeros(batch, dtype=np.intp)
    converged = np.zeros(batch, dtype=bool)
    plain = spec.detached()
    index = np.flatnonzero(usable)
    if index.size:
        sub = xp.asarray(index, device=device_of(spec.up))
        solved, conv, its, why = _solve(
            plain.take(sub), xp.take(theta, sub, axis=0), max_iterations
        )
        theta = put_rows(xp, theta, index, solved)
        converged[index], iterations[index] = conv, its
        for k, i in enumerate(index):
            messages[i] = why[k]
    theta = _attached_step(spec, theta, usable)
    final, _ = residuals(plain, detach(theta))
    data = to_numpy(final)[:, : 2 * spec.pixels.shape[0]]  # the field's, not the priors'
    rms = np.sqrt(np.mean(data**2, axis=1))
    rms[counts == 0] = math.nan
    return BatchCalibration(
        camera=batch_cameras(problem, theta),
        converged=converged,
        rms=rms.astype(np.float64),
        iterations=iterations,
        messages=tuple(messages),
    )


# -- set-up ------------------------------------------------------------------------------------


def _grid(height: int, width: int, max_pixels: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns of a regular grid of at most ``max_pixels`` pixels."""
    stride = max(1, math.ceil(math.sqrt(height * width / max_pixels)))
    while math.ceil(height / stride) * math.ceil(width / stride) > max_pixels:
        stride += 1
    start_r, start_c = (height - 1) % stride // 2, (width - 1) % stride // 2
    return np.arange(start_r, height, stride), np.arange(start_c, width, stride)


def _observations(
    fields: PerspectiveField, problem: Problem, max_pixels: int, up_weight: float
) -> BatchSpec:
    """The grid's observations of every item, their weights, and the bounds of ``θ``."""
    xp = fields.xp
    batch, height, width = fields.shape
    rows, cols = _grid(height, width, max_pixels)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    device = device_of(fields.latitude)
    flat = xp.asarray((rr * width + cc).ravel(), device=device)
    f64 = xp.float64
    lat = xp.take(xp.reshape(xp.astype(fields.latitude, f64), (batch, -1)), flat, axis=1)
    up = xp.take(xp.reshape(xp.astype(fields.up, f64), (batch, -1, 2)), flat, axis=1)
    valid = xp.take(xp.reshape(fields.valid, (batch, -1)), flat, axis=1)
    valid = valid & xp.isfinite(lat) & xp.all(xp.isfinite(up), axis=-1)
    down = xp.asarray([0.0, -1.0], dtype=f64, device=device)
    up = xp.where(valid[..., None], up, down)
    lat = xp.where(valid, lat, 0.0)
    weight = xp.astype(valid, f64)
    count = xp.sum(weight, axis=1, keepdims=True)
    weight = weight * (weight.shape[1] / xp.where(count > 0, count, 1.0))  # mean 1 per item
    pixels = np.stack([cc.ravel() + 0.5, rr.ravel() + 0.5], axis=-1)
    low, high = problem.bounds()
    return BatchSpec(
        problem=problem,
        pixels=xp.asarray(pixels, dtype=f64, device=device),
        up=up,
        latitude=lat,
        sqrt_up=xp.sqrt(2.0 * up_weight * weight),
        sqrt_latitude=xp.sqrt(2.0 * (1.0 - up_weight) * weight),
        low=xp.asarray(low, dtype=f64, device=device),
        high=xp.asarray(high, dtype=f64, device=device),
    )


def _with_priors(spec: BatchSpec, theta: Array) -> BatchSpec:
    """``spec`` with the model's declared priors weighted by each item's start (``τ_i``)."""
    terms = declared_priors(spec.problem)
    if not terms:
        return spec
    xp = namespace(spec.up)
    device = device_of(spec.up)
    r, _ = residuals(spec, detach(theta))
    r = detach(r)
    used = xp.sum(
        xp.astype(xp.concat([spec.sqrt_up, spec.sqrt_latitude], axis=1) > 0, xp.float64), axis=1
    )
    dof = xp.maximum(used - spec.problem.size, 1.0)
    tau = xp.maximum(xp.sum(r * r, axis=1) / dof, MIN_WEIGHT)
    tau = xp.where(xp.isfinite(tau), tau, MIN_WEIGHT)
    sigma = xp.asarray([t.sigma for t in terms], dtype=xp.float64, device=device)
    names = spec.problem.names
    return dataclasses.replace(
        spec,
        prior_index=tuple(names.index(t.name) for t in terms),
        prior_mean=xp.asarray([t.mean for t in terms], dtype=xp.float64, device=device),
        prior_weight=xp.sqrt(tau)[:, None] / sigma[None, :],
    )


def _starts(
    fields: PerspectiveField,
    problem: Problem,
    initial: Camera | None,
    estimate: Sequence[str] | None,
    start_pixels: int,
    up_weight: float,
    max_iterations: int,
) -> tuple[NDArray[np.float64], list[str]]:
    """Each item's start ``θ`` (``(B, P)``) and ``""`` or why it has none."""
    batch = fields.shape[0]
    out = np.zeros((batch, problem.size))
    messages = [""] * batch
    if initial is not None:
        if not isinstance(initial, IntrinsicCamera) or type(initial).model != problem.model.model:
            raise InvalidInputError(
                f"initial must be a batch of {problem.model.model} cameras; got "
                f"{type(initial).__name__}"
            )
        if initial.batch_shape != (batch,) or (initial.height, initial.width) != fields.shape[1:]:
            raise InvalidInputError(
                f"initial must be a batch of {batch} cameras of {fields.shape[2]}×"
                f"{fields.shape[1]} (W×H); got batch shape {initial.batch_shape} of "
                f"{initial.width}×{initial.height}"
            )
        for i, cam in enumerate(initial):
            assert isinstance(cam, IntrinsicCamera)  # an item of an IntrinsicCamera batch
            out[i] = problem.pack_camera(cam)
        return out, messages
    from .solve import calibrate  # the NumPy driver: a start per item

    host = fields.to_numpy()
    for i in range(batch):
        item = host[i]
        if not item.valid.any():
            messages[i] = "no valid pixel to fit"
            continue
        try:
            result = calibrate(
                item,
                problem.model.model,
                estimate=estimate,
                estimate_principal_point=problem.estimate_cx or problem.estimate_cy,
                separate_focals=problem.separate_focals,
                max_pixels=start_pixels,
                up_weight=up_weight,
                max_iterations=max_iterations,
            )
        except PFieldsError as error:
            messages[i] = f"no start: {error}"
            continue
        camera = result.camera
        assert isinstance(camera, IntrinsicCamera)
        out[i] = problem.pack_camera(camera)
    return out, messages


# -- the solve ---------------------------------------------------------------------------------


def _solve(
    spec: BatchSpec, theta: Array, max_iterations: int
) -> tuple[Array, NDArray[np.bool_], NDArray[np.intp], list[str]]:
    """Levenberg–Marquardt for every item, each with its own damping and stop."""
    xp = namespace(theta)
    batch, size = theta.shape
    device = device_of(theta)
    r, _ = residuals(spec, theta)
    cost = 0.5 * xp.sum(r * r, axis=1)
    damping = xp.full((batch,), 1e-3, dtype=xp.float64, device=device)
    active = np.ones(batch, dtype=bool)
    converged = np.zeros(batch, dtype=bool)
    iterations = np.zeros(batch, dtype=np.intp)
    why = ["the iteration limit was reached"] * batch
    eye = xp.asarray(np.eye(size), dtype=xp.float64, device=device)
    for _ in range(max_iterations):
        index = np.flatnonzero(active)
        if not index.size:
            break
        sub = xp.asarray(index, device=device)
        s, t, rs = spec.take(sub), xp.take(theta, sub, axis=0), xp.take(r, sub, axis=0)
        cs = xp.take(cost, sub, axis=0)
        mu = xp.take(damping, sub, axis=0)
        jac = jacobian(s, t, rs)
        hess, grad = normal_equations(jac, rs)
        diag = xp.sum(hess * eye, axis=-1)
        scale = xp.maximum(diag, 1e-12 * xp.max(diag, axis=1, keepdims=True) + 1e-300)
        system = hess + (mu[:, None] * scale)[:, :, None] * eye
        step = -xp.linalg.solve(system, grad[..., None])[..., 0]
        trial = xp.clip(t + step, s.low, s.high)
        rt, inside = residuals(s, trial)
        ct = 0.5 * xp.sum(rt * rt, axis=1)
        better = inside & (ct < cs)
        theta = put_rows(xp, theta, index, xp.where(better[:, None], trial, t))
        r = put_rows(xp, r, index, xp.where(better[:, None], rt, rs))
        cost = put_rows(xp, cost, index, xp.where(better, ct, cs))
        damping = put_rows(xp, damping, index, xp.where(better, mu * 0.3, mu * 4.0))
        iterations[index] += 1
        moved = to_numpy(xp.max(xp.abs(trial - t) / xp.maximum(xp.abs(t), 1.0), axis=1))
        ok = to_numpy(better)
        drop = to_numpy(cs - ct) <= COST_TOLERANCE * to_numpy(cs)
        exact = to_numpy(ct) <= 1e-30 * to_numpy(xp.sum(s.sqrt_up * s.sqrt_up, axis=1))
        stall = ~ok & (to_numpy(mu) * 4.0 > MAX_DAMPING)
        # a step too small to matter is the optimum unless the damping alone made it so
        small = (moved <= STEP_TOLERANCE) & (to_numpy(mu) <= 1.0)
        done = (ok & (drop | exact)) | small
        for k, i in enumerate(index):
            if done[k]:
                active[i], converged[i], why[i] = False, True, "converged"
            elif stall[k]:
                active[i], why[i] = False, "no step lowers the cost (stalled)"
    return theta, converged, iterations, why


def _attached_step(spec: BatchSpec, theta: Array, usable: NDArray[np.bool_]) -> Array:
    """One Gauss–Newton step from the detached ``θ*`` with the residuals attached.

    ``θ* − (JᵀJ)⁻¹ Jᵀ r(θ*, f)``: unchanged at the optimum, the implicit derivative of the
    minimiser in the fields ``f`` (module docstring). Items not usable keep ``θ*``.
    """
    xp = namespace(theta, spec.up)
    index = np.flatnonzero(usable)
    if not index.size:
        return theta
    sub = xp.asarray(index, device=device_of(theta))
    fixed = detach(xp.take(theta, sub, axis=0))
    attached = spec.take(sub)
    r, _ = residuals(attached, fixed)
    jac = jacobian(attached.detached(), fixed, detach(r))
    hess, _ = normal_equations(jac, detach(r))
    size = theta.shape[1]
    eye = xp.asarray(np.eye(size), dtype=xp.float64, device=device_of(theta))
    diag = xp.sum(hess * eye, axis=-1)
    ridge = RIDGE * xp.max(diag, axis=1) + 1e-300
    grad = (xp.permute_dims(jac, (0, 2, 1)) @ r[..., None])[..., 0]
    step = xp.linalg.solve(hess + ridge[:, None, None] * eye, grad[..., None])[..., 0]
    return put_rows(xp, detach(theta), index, fixed - step)
