"""Many images of one camera: shared intrinsics, per-image orientation, one sparse problem.

[`calibrate_many`][pfields.calibrate_many] fits the frames of a video or a photo burst
together: every image keeps its own roll and pitch (and whatever is not shared), the
intrinsics named in ``shared`` are one set of unknowns for all. The normal equations of
that problem have a block-arrow structure — a dense block for the shared parameters, one
small block per image, and the couplings between them — so each Levenberg–Marquardt step
is solved through the Schur complement of the per-image blocks, in time linear in the
number of images. The covariance is the sandwich of the joint fit, each image with its own
estimate of its residuals' spatial correlation (images are independent of each other).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..cameras import Camera, Pinhole
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from .diagnostics import diagnose
from .fit import ImageFit, ImagePoint
from .prepare import (
    DEFAULT_LOSS,
    DEFAULT_LOSS_SCALE,
    DEFAULT_MAX_PIXELS,
    TOLERANCE,
    Fitted,
    Loss,
    Setup,
    best_starts,
    prepare,
    solve_image,
)
from .priors import Prior, PriorTerm, prior_values, prior_weights
from .problem import F64
from .result import CalibrationResult, failure, standard_errors
from .solver import levenberg_marquardt
from .uncertainty import (
    condition_number,
    correlated_score,
    correlation_matrix,
    unseparated,
)

__all__ = ["ManyCalibrationResult", "calibrate_many", "shared_names"]

#: User names of parameters that map to a log-focal entry of ``θ``.
_FOCAL_NAMES = {"focal": "log_focal", "fx": "log_fx", "fy": "log_fy"}


@dataclasses.dataclass(frozen=True)
class ManyCalibrationResult:
    """What [`calibrate_many`][pfields.calibrate_many] found.

    Attributes
    ----------
    results : tuple of CalibrationResult
        One per field, in order: its camera, and its ``covariance`` / ``stderr`` /
        ``correlation`` over its own parameters (``parameter_names``), the shared ones
        included — the marginals of the joint covariance. Fields that could not be used
        (no usable pixels, no start) have a failed result and take no part in the joint
        fit.
    shared : tuple of str
        The shared parameters (``focal`` or ``fx``, ``fy``; ``cx``, ``cy``; the model's
        own), as named in ``stderr``.
    success : bool
        The joint solve converged, the field determines every parameter, and every field
        took part.
    message : str
        What happened, followed by the ``warnings``.
    cost : float
        The joint robust cost (the images' costs summed).
    iterations, nfev : int
        Jacobian and residual evaluations of the joint solve.
    elapsed : float
        Wall time of the call in seconds (the per-image starting fits included).
    warnings : tuple of str
        Fields left out, and each image's warnings prefixed with its index.
    """

    results: tuple[CalibrationResult, ...]
    shared: tuple[str, ...]
    success: bool
    message: str
    cost: float
    iterations: int
    nfev: int
    elapsed: float
    warnings: tuple[str, ...] = ()

    @property
    def cameras(self) -> tuple[Camera | None, ...]:
        """The estimated camera of each field."""
        return tuple(r.camera for r in self.results)

    @property
    def shared_stderr(self) -> dict[str, float]:
        """Standard errors of the shared parameters (``stderr`` units)."""
        for r in self.results:
            if r.success or r.camera is not None:
                return {n: r.stderr[n] for n in self.shared if n in r.stderr}
        return dict.fromkeys(self.shared, math.inf)

    def as_dict(self) -> dict[str, Any]:
        """Every attribute as plain Python values."""
        return {
            "results": [r.as_dict() for r in self.results],
            "shared": list(self.shared),
            "success": self.success,
            "message": self.message,
            "cost": self.cost,
            "iterations": self.iterations,
            "nfev": self.nfev,
            "elapsed": self.elapsed,
            "warnings": list(self.warnings),
        }


def shared_names(setup: Setup) -> tuple[str, ...]:
    """Parameters that may be shared (user names), in the order of ``θ``."""
    out = []
    for name in setup.problem.names:
        if name in ("roll", "pitch"):
            out.append(name)
        elif name.startswith("log_"):
            out.append({v: k for k, v in _FOCAL_NAMES.items()}[name])
        else:
            out.append(name)
    return tuple(out)


def _check_shared(shared: Sequence[str] | None, setup: Setup) -> tuple[str, ...]:
    allowed = shared_names(setup)
    if shared is None:
        return tuple(n for n in allowed if n not in ("roll", "pitch"))
    if isinstance(shared, str):
        raise InvalidTypeError(f"shared must be a sequence of names; got {shared!r}")
    names = list(shared)
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise InvalidInputError(
            f"shared names {unknown}, which this fit does not estimate; it estimates "
            f"{', '.join(allowed)}"
        )
    return tuple(n for n in allowed if n in names)


def _per_field(value: Any, count: int, name: str) -> list[Any]:
    """``value`` for every field: None, one value for all, or a sequence of ``count``."""
    if value is None or isinstance(value, (np.ndarray, Camera)):
        return [value] * count
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != count:
            raise InvalidInputError(
                f"{name} must have one entry per field ({count}); got {len(value)}"
            )
        return list(value)
    return [value] * count


@dataclasses.dataclass(frozen=True)
class _Layout:
    """Where each image's parameters live in the joint vector ``z``.

    ``z = (shared, local of image 0, local of image 1, …)``; ``shared_index`` and
    ``local_index`` are positions in one image's ``θ``.
    """

    shared_index: NDArray[np.intp]
    local_index: NDArray[np.intp]
    count: int

    @property
    def shared(self) -> int:
        return int(self.shared_index.size)

    @property
    def local(self) -> int:
        return int(self.local_index.size)

    @property
    def size(self) -> int:
        return self.shared + self.count * self.local

    def theta(self, z: F64, i: int) -> F64:
        """Image ``i``'s parameter vector."""
        out = np.empty(self.shared + self.local)
        out[self.shared_index] = z[: self.shared]
        start = self.shared + i * self.local
        out[self.local_index] = z[start : start + self.local]
        return out

    def pack(self, thetas: list[F64]) -> F64:
        """``z`` from the images' vectors (the shared part: their median)."""
        shared = np.median(np.stack([t[self.shared_index] for t in thetas]), axis=0)
        return np.concatenate([shared, *[t[self.local_index] for t in thetas]])


@dataclasses.dataclass(frozen=True)
class _BlockSystem:
    """The block-arrow normal system ``H δ = −g`` of the joint problem.

    ``hss (S, S)``, ``hsl (n, S, L)``, ``hll (n, L, L)``; ``gs (S,)``, ``gl (n, L)``.
    """

    hss: F64
    hsl: F64
    hll: F64
    gs: F64
    gl: F64

    def gradient(self) -> F64:
        """``g`` in the order of ``z``."""
        return np.concatenate([self.gs, self.gl.reshape(-1)])

    def diagonal(self) -> F64:
        """``diag H``."""
        return np.concatenate(
            [np.diagonal(self.hss), np.diagonal(self.hll, axis1=1, axis2=2).reshape(-1)]
        )

    def solve(self, mu: float, free: NDArray[np.bool_]) -> F64 | None:
        """The damped step by the Schur complement of the per-image blocks."""
        s = self.hss.shape[0]
        n, ell = self.gl.shape
        fs = free[:s]
        fl = free[s:].reshape(n, ell)
        scale = max(1.0, float(np.max(np.abs(self.hss), initial=0.0)))
        hss = self.hss + mu * np.diag(np.maximum(np.diagonal(self.hss), 1e-30 * scale))
        dl = np.diagonal(self.hll, axis1=1, axis2=2)
        hll = self.hll + mu * _diag(np.maximum(dl, 1e-30 * scale))
        hsl, gs, gl = self.hsl.copy(), -self.gs.copy(), -self.gl.copy()
        # frozen parameters: their rows and columns become the identity, their step 0
        hss[~fs, :] = 0.0
        hss[:, ~fs] = 0.0
        hss[~fs, ~fs] = 1.0
        gs[~fs] = 0.0
        hsl[:, ~fs, :] = 0.0
        hsl = hsl * fl[:, None, :]
        hll = hll * (fl[:, :, None] & fl[:, None, :])
        hll = hll + _diag((~fl).astype(np.float64))
        gl = gl * fl
        try:
            inv = np.linalg.inv(hll)  # (n, L, L)
            k = hsl @ inv  # (n, S, L)
            schur = hss - np.einsum("nsl,ntl->st", k, hsl)
            rhs = gs - np.einsum("nsl,nl->s", k, gl)
            ds = np.linalg.solve(schur, rhs)
            dl_step = np.einsum("nlm,nm->nl", inv, gl - np.einsum("nsl,s->nl", hsl, ds))
        except np.linalg.LinAlgError:
            return None
        step = np.concatenate([ds, dl_step.reshape(-1)])
        return step if bool(np.isfinite(step).all()) else None

    def curvature(self, step: F64) -> float:
        """``δᵀ H δ``."""
        s = self.hss.shape[0]
        n, ell = self.gl.shape
        ds, dl = step[:s], step[s:].reshape(n, ell)
        cross = float(np.einsum("s,nsl,nl->", ds, self.hsl, dl))
        local = float(np.einsum("nl,nlm,nm->", dl, self.hll, dl))
        return float(ds @ self.hss @ ds) + 2.0 * cross + local


def _diag(values: F64) -> F64:
    """``(n, L)`` → ``(n, L, L)`` diagonal matrices."""
    out = np.zeros((*values.shape, values.shape[-1]))
    idx = np.arange(values.shape[-1])
    out[..., idx, idx] = values
    return out


@dataclasses.dataclass(frozen=True)
class _JointPoint:
    """The joint problem at ``z``: the images' points and the shared priors."""

    cost: float
    points: tuple[ImagePoint, ...]
    prior_residuals: F64
    prior_jacobian: F64 | None  # (K, S) over the shared parameters
    layout: _Layout

    def system(self) -> _BlockSystem | None:
        """The block-arrow normal system."""
        if any(p.normal is None for p in self.points) or self.prior_jacobian is None:
            return None
        lay = self.layout
        si, li = lay.shared_index, lay.local_index
        hss = np.zeros((lay.shared, lay.shared))
        gs = np.zeros(lay.shared)
        hsl, hll, gl = [], [], []
        for p in self.points:
            normal = p.normal
            assert normal is not None
            h, g = normal.hessian, normal.grad
            hss += h[np.ix_(si, si)]
            gs += g[si]
            hsl.append(h[np.ix_(si, li)])
            hll.append(h[np.ix_(li, li)])
            gl.append(g[li])
        pj = self.prior_jacobian
        hss += pj.T @ pj
        gs += pj.T @ self.prior_residuals
        return _BlockSystem(
            hss,
            np.array(hsl).reshape(lay.count, lay.shared, lay.local),
            np.array(hll).reshape(lay.count, lay.local, lay.local),
            gs,
            np.array(gl).reshape(lay.count, lay.local),
        )


@dataclasses.dataclass(frozen=True)
class _Joint:
    """The joint least-squares problem: one fit per image, the shared priors."""

    fits: tuple[ImageFit, ...]
    layout: _Layout
    shared_priors: tuple[PriorTerm, ...] = ()
    shared_prior_weight: F64 | None = None

    def evaluate(self, z: F64, jacobian: bool) -> _JointPoint:
        lay = self.layout
        points = tuple(f.evaluate(lay.theta(z, i), jacobian) for i, f in enumerate(self.fits))
        cost = float(sum(p.cost for p in points))
        p = np.zeros(0)
        pj: F64 | None = np.zeros((0, lay.shared)) if jacobian else None
        if self.shared_priors and self.shared_prior_weight is not None:
            first = self.fits[0]
            values, grads = prior_values(
                self.shared_priors, first.problem, first.plugin, lay.theta(z, 0)
            )
            p = self.shared_prior_weight * values
            cost += 0.5 * float(p @ p)
            if jacobian:
                pj = (self.shared_prior_weight[:, None] * grads)[:, lay.shared_index]
        return _JointPoint(cost, points, p, pj, lay)


def calibrate_many(
    fields: Sequence[PerspectiveField],
    model: str = Pinhole.model,
    *,
    shared: Sequence[str] | None = None,
    estimate: Sequence[str] | None = None,
    estimate_principal_point: bool = True,
    separate_focals: bool = False,
    weights: Sequence[ArrayLike | None] | None = None,
    masks: Sequence[ArrayLike | None] | None = None,
    loss: Loss = DEFAULT_LOSS,
    loss_scale: float = DEFAULT_LOSS_SCALE,
    initial: Camera | Sequence[Camera] | None = None,
    max_pixels: int | None = DEFAULT_MAX_PIXELS,
    up_weight: float = 0.5,
    max_iterations: int = 200,
    priors: Mapping[str, Prior] | None = None,
) -> ManyCalibrationResult:
    """Calibrate many fields of one camera at once: shared intrinsics, per-image orientation.

    Parameters
    ----------
    fields : sequence of PerspectiveField
        Image fields of the same size (frames of a video, a photo burst).
    model : str, optional
        The camera model (any of ``calibratable_models()``; default ``"pinhole"``).
    shared : sequence of str, optional
        Parameters common to every image: any of ``focal`` (or ``fx``, ``fy``), ``cx``,
        ``cy``, the model's own estimated parameters, and even ``roll`` or ``pitch``.
        Default: every intrinsic (all but roll and pitch). The others are estimated per
        image.
    estimate, estimate_principal_point, separate_focals : optional
        As for [`calibrate`][pfields.calibrate], for every image.
    loss, loss_scale, max_pixels, up_weight, max_iterations : optional
        As for ``calibrate``, for every image: each image's own fit spends at most
        ``max_iterations`` iterations; the joint fit at most ``max_iterations`` per
        parameter of the joint problem.
    weights, masks : sequence of array_like or None, optional
        Per-image weights and masks (one entry per field, each as in ``calibrate``).
    initial : Camera or sequence of Camera, optional
        A start for every image, or one per image.
    priors : mapping of str to (float, float), optional
        Gaussian priors as in ``calibrate``: on a shared parameter it counts once, on a
        per-image parameter once per image.

    Returns
    -------
    ManyCalibrationResult
        Per-image results (cameras, marginal covariances) and the joint report.

    Raises
    ------
    InvalidTypeError, InvalidInputError
        As ``calibrate`` for any field; also fields of different sizes, unknown
        ``shared`` names, per-image sequences of the wrong length, no fields.

    Notes
    -----
    Each image is first calibrated on its own (its closed-form start and fit); the shared
    parameters start at the median of those fits. The joint Levenberg–Marquardt solve
    minimises the sum of the images' robust costs (plus the priors); its block-arrow
    normal equations are solved by the Schur complement of the per-image blocks. The
    covariance is ``H⁻¹ B H⁻¹`` with ``B`` block-diagonal over the images, each block
    from that image's residual correlation, and is formed block by block too.

    Examples
    --------
    >>> import math, pfields as pf
    >>> cams = [pf.Pinhole.from_degrees(160, 120, vfov_deg=60, roll_deg=r, pitch_deg=p,
    ...                                 cx=70.0, cy=65.0) for r, p in [(5, 10), (-8, 20)]]
    >>> res = pf.calibrate_many([pf.perspective_field(c) for c in cams])
    >>> res.shared, res.success, round(res.cameras[1].cx, 6)
    (('focal', 'cx', 'cy'), True, 70.0)
    """
    start = time.perf_counter()
    if isinstance(fields, PerspectiveField) or not isinstance(fields, Sequence):
        raise InvalidTypeError(
            f"fields must be a sequence of PerspectiveField; got {type(fields).__name__}"
        )
    if len(fields) == 0:
        raise InvalidInputError("fields must hold at least one field; got none")
    count = len(fields)
    weight_list = _per_field(weights, count, "weights")
    mask_list = _per_field(masks, count, "masks")
    initial_list = _per_field(initial, count, "initial")
    setups = [
        prepare(
            field,
            model,
            estimate=estimate,
            estimate_principal_point=estimate_principal_point,
            separate_focals=separate_focals,
            weights=weight_list[i],
            mask=mask_list[i],
            loss=loss,
            loss_scale=loss_scale,
            initial=initial_list[i],
            max_pixels=max_pixels,
            up_weight=up_weight,
            max_iterations=max_iterations,
            priors=priors,
        )
        for i, field in enumerate(fields)
    ]
    shapes = {s.field.shape for s in setups}
    if len(shapes) > 1:
        raise InvalidInputError(
            f"fields must all have the same size to share a camera; got {sorted(shapes)}"
        )
    names = _check_shared(shared, setups[0])
    # 1. every image on its own: the starts, the priors' weights
    singles: list[Fitted | None] = []
    for setup in setups:
        starts = best_starts(setup) if setup.samples.count * 2 > setup.problem.size else []
        singles.append(solve_image(setup, starts)[1] if starts else None)
    used = [i for i, f in enumerate(singles) if f is not None]
    left_out = [i for i in range(count) if i not in used]
    if not used:
        failed = tuple(
            failure(s.problem, "no usable start", start, pixel_count=s.samples.count, initial=None)
            for s in setups
        )
        return ManyCalibrationResult(
            failed,
            names,
            False,
            "no field could be calibrated",
            math.nan,
            0,
            0,
            time.perf_counter() - start,
        )
    user = shared_names(setups[0])
    shared_index = np.array([k for k, n in enumerate(user) if n in names], dtype=np.intp)
    local_index = np.array([k for k, n in enumerate(user) if n not in names], dtype=np.intp)
    layout = _Layout(shared_index, local_index, len(used))
    fitted = [singles[i] for i in used]
    fits = tuple(f.fit for f in fitted if f is not None)
    own = setups[0].problem.own
    shared_terms = tuple(t for t in setups[0].fit.priors if _prior_on(t, names, own))
    local_terms = tuple(t for t in setups[0].fit.priors if not _prior_on(t, names, own))
    fits = tuple(_local_priors(fit, local_terms) for fit in fits)
    shared_weight = _shared_prior_weights(shared_terms, fitted) if shared_terms else None
    joint = _Joint(fits, layout, shared_terms, shared_weight)
    z0 = layout.pack([f.theta for f in fitted if f is not None])
    low, high = (_joint_bounds(b, layout) for b in setups[0].problem.bounds())
    solution = levenberg_marquardt(
        joint.evaluate,
        z0,
        low,
        high,
        max_nfev=max_iterations * layout.size,
        tolerance=TOLERANCE,
        jacobian_with_residuals=setups[0].plugin.analytic,
    )
    point = solution.point
    assert isinstance(point, _JointPoint)
    covariances, determined = _joint_covariance(joint, point)
    hessians = _frame_hessians(joint, point)
    results: list[CalibrationResult | None] = [None] * count
    warnings: list[str] = [f"field {i}: left out (no usable start)" for i in left_out]
    ok = solution.status > 0 and determined and math.isfinite(point.cost)
    nfev = solution.nfev + sum(f.nfev for f in fitted if f is not None)
    for k, i in enumerate(used):
        setup = setups[i]
        theta = layout.theta(solution.theta, k)
        image_point = point.points[k]
        covariance = covariances[k]
        covariance.setflags(write=False)
        stderr = standard_errors(setup.plugin, setup.problem, theta, covariance)
        camera = setup.problem.camera(theta)
        correlation = correlation_matrix(covariance)
        correlation.setflags(write=False)
        single = fitted[k]
        assert single is not None
        uncertainty = dataclasses.replace(single.uncertainty, covariance=covariance)
        joint_fitted = dataclasses.replace(
            single, theta=theta, point=image_point, uncertainty=uncertainty
        )
        image_warnings = diagnose(
            setup, joint_fitted, camera, stderr, correlation, check_model=False
        )
        warnings += [f"field {i}: {w}" for w in image_warnings]
        message = solution.message if ok else f"joint fit failed: {solution.message}"
        results[i] = CalibrationResult(
            camera=camera,
            success=ok,
            message="; ".join([message, *image_warnings]),
            cost=image_point.data_cost,
            iterations=solution.njev,
            nfev=solution.nfev,
            covariance=covariance,
            parameter_names=setup.problem.names,
            stderr=stderr,
            pixel_count=setup.samples.count,
            initial_camera=setup.problem.camera(single.theta),
            elapsed=time.perf_counter() - start,
            warnings=image_warnings,
            condition_number=condition_number(hessians[k]),
            correlation=correlation,
            correlation_length=single.uncertainty.correlation.length_px,
            effective_pixels=single.uncertainty.correlation.effective_samples,
            priors=setup.priors,
            unseparated=unseparated(hessians[k], setup.problem.names),
            held=dict(setup.problem.fixed),
        )
    for i in left_out:
        s = setups[i]
        results[i] = failure(
            s.problem,
            "left out of the joint fit: no usable start (no usable pixels or no closed form)",
            start,
            pixel_count=s.samples.count,
            initial=None,
        )
    message = solution.message
    if not determined:
        message += "; the fields do not determine every parameter (singular Hessian)"
    if solution.status <= 0:
        message = f"did not converge: {message}"
    if warnings:
        message += "; " + "; ".join(warnings)
    final = tuple(r for r in results if r is not None)
    return ManyCalibrationResult(
        results=final,
        shared=names,
        success=ok and not left_out,
        message=message,
        cost=float(sum(p.data_cost for p in point.points)),
        iterations=solution.njev,
        nfev=nfev,
        elapsed=time.perf_counter() - start,
        warnings=tuple(warnings),
    )


def _prior_on(term: PriorTerm, shared: tuple[str, ...], own: tuple[str, ...]) -> bool:
    """The prior depends on shared parameters only (``vfov``: the focal and own ones)."""
    if term.name == "vfov":
        return ("focal" in shared or "fy" in shared) and all(n in shared for n in own)
    return term.name in shared


def _local_priors(fit: ImageFit, terms: tuple[PriorTerm, ...]) -> ImageFit:
    """The image's fit with only its per-image priors (weights kept from its own fit)."""
    if fit.prior_weight is None or not fit.priors:
        return dataclasses.replace(fit, priors=(), prior_weight=None)
    keep = [k for k, t in enumerate(fit.priors) if t in terms]
    return dataclasses.replace(
        fit,
        priors=tuple(fit.priors[k] for k in keep),
        prior_weight=fit.prior_weight[keep] if keep else None,
    )


def _shared_prior_weights(terms: tuple[PriorTerm, ...], fitted: list[Fitted | None]) -> F64:
    """Weights of the shared priors: the median over the images of their own weights."""
    weights = []
    for f in fitted:
        assert f is not None
        index = [f.fit.priors.index(t) for t in terms]
        if f.fit.prior_weight is not None:
            weights.append(f.fit.prior_weight[index])
        else:  # pragma: no cover - solve_image weights every prior
            weights.append(
                prior_weights(terms, np.zeros((len(terms), 1)), np.eye(1), np.eye(1), 0.0)
            )
    out: F64 = np.median(np.array(weights), axis=0)
    return out


def _joint_bounds(bounds: F64, layout: _Layout) -> F64:
    """One image's bounds, laid out over ``z``."""
    return np.concatenate(
        [bounds[layout.shared_index], np.tile(bounds[layout.local_index], layout.count)]
    )


def _frame_hessians(joint: _Joint, point: _JointPoint) -> list[F64]:
    """What the joint fit knows of each image's ``θ``: its Hessian with the others eliminated.

    Image ``i``'s block over (shared, local) with the other images' information on the
    shared parameters added, ``[[H_ss − Σ_{j≠i} K_j H_js, H_si], [H_is, H_ii]]``
    (``K_j = H_sj H_jj⁺``, a pseudo-inverse so that an image whose own parameters are not
    determined still counts), in the order of the image's ``parameter_names``: its inverse
    is the marginal of the joint inverse Hessian. ``unseparated`` and ``condition_number``
    of a frame's result read it.
    """
    lay = joint.layout
    system = point.system()
    assert system is not None
    si, li = lay.shared_index, lay.local_index
    p_size = lay.shared + lay.local
    with np.errstate(all="ignore"):
        k = system.hsl @ np.linalg.pinv(system.hll, hermitian=True)  # (n, S, L)
        taken = np.einsum("nsl,ntl->nst", k, system.hsl)  # K_j H_js
    out = []
    for i in range(lay.count):
        full = np.empty((p_size, p_size))
        full[np.ix_(si, si)] = system.hss - (taken.sum(axis=0) - taken[i])
        full[np.ix_(si, li)] = system.hsl[i]
        full[np.ix_(li, si)] = system.hsl[i].T
        full[np.ix_(li, li)] = system.hll[i]
        out.append(full)
    return out


def _joint_covariance(joint: _Joint, point: _JointPoint) -> tuple[list[F64], bool]:
    """Each image's marginal covariance over its own ``θ`` (shared and local), by blocks.

    With ``K_i = H_si H_ii⁻¹``, ``S = H_ss − Σ K_i H_is`` (the Schur complement),
    ``V_i = [I, −K_i]`` and ``W_i = [0, H_ii⁻¹]``: ``Cov_ss = S⁻¹ (Σ V_i B_i V_iᵀ) S⁻¹``,
    ``Cov_js = −K_jᵀ Cov_ss + W_j B_j V_jᵀ S⁻¹`` and
    ``Cov_jj = K_jᵀ Cov_ss K_j − K_jᵀ S⁻¹ V_j B_j W_jᵀ − (…)ᵀ + W_j B_j W_jᵀ``.
    """
    lay = joint.layout
    system = point.system()
    assert system is not None
    s_size, ell = lay.shared, lay.local
    p_size = s_size + ell
    bad = [np.full((p_size, p_size), np.inf) for _ in range(lay.count)]
    si, li = lay.shared_index, lay.local_index
    # per-image B over (shared, local), from each image's own residual correlation
    blocks = []
    for fit, p in zip(joint.fits, point.points, strict=True):
        assert p.jacobian is not None
        _, b = correlated_score(fit.samples, p.influence, p.jacobian, p.curvature_weight)
        if fit.active_priors and p.prior_jacobian is not None:
            assert fit.prior_weight is not None
            tau = (fit.prior_weight * np.array([t.sigma for t in fit.priors])) ** 2
            b = b + p.prior_jacobian.T @ (p.prior_jacobian * tau[:, None])
        order = np.concatenate([si, li])
        blocks.append(b[np.ix_(order, order)])
    try:
        inv = np.linalg.inv(system.hll)
        k = system.hsl @ inv  # (n, S, L)
        schur = system.hss - np.einsum("nsl,ntl->st", k, system.hsl)
        values = np.linalg.eigvalsh(schur) if s_size else np.ones(1)
        local_values = np.linalg.eigvalsh(system.hll) if ell else np.ones((1, 1))
        if not (values[0] > 1e-20 * abs(values[-1]) and (local_values[:, 0] > 0).all()):
            return bad, False
        schur_inv = np.linalg.inv(schur) if s_size else np.zeros((0, 0))
    except np.linalg.LinAlgError:
        return bad, False
    q = np.zeros((s_size, s_size))
    if (
        joint.shared_priors
        and joint.shared_prior_weight is not None
        and point.prior_jacobian is not None
    ):
        tau = (joint.shared_prior_weight * np.array([t.sigma for t in joint.shared_priors])) ** 2
        q += point.prior_jacobian.T @ (point.prior_jacobian * tau[:, None])
    vs, ws = [], []
    for i, b in enumerate(blocks):
        v = np.concatenate([np.eye(s_size), -k[i]], axis=1)
        w = np.concatenate([np.zeros((ell, s_size)), inv[i]], axis=1)
        q += v @ b @ v.T
        vs.append(v)
        ws.append(w)
    cov_ss = schur_inv @ q @ schur_inv
    out = []
    for i, b in enumerate(blocks):
        kt = k[i].T
        cross = ws[i] @ b @ vs[i].T @ schur_inv  # W_j B_j V_jᵀ S⁻¹
        cov_js = -kt @ cov_ss + cross
        cov_jj = kt @ cov_ss @ k[i] - kt @ cross.T - cross @ k[i] + ws[i] @ b @ ws[i].T
        full = np.empty((p_size, p_size))
        full[np.ix_(si, si)] = cov_ss
        full[np.ix_(li, si)] = cov_js
        full[np.ix_(si, li)] = cov_js.T
        full[np.ix_(li, li)] = cov_jj
        out.append(0.5 * (full + full.T))
    return out, True
