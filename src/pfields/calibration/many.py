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
from numpy.typing import ArrayLike

from ..cameras import Camera, Pinhole
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from .diagnostics import diagnose
from .fit import ImageFit
from .held import HeldSpread, HeldWidening, check_held_spread, held_cross, widening_of
from .joint import Joint, JointPoint, Layout, frame_hessians, joint_bounds, joint_covariance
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
from .priors import Prior, PriorTerm, prior_weights
from .problem import F64
from .result import CalibrationResult, failure, standard_errors
from .solver import levenberg_marquardt
from .uncertainty import (
    condition_number,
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
        included — the marginals of the joint covariance, widened by the held parameters
        (``held_spread``; ``held_covariance`` the widening). Fields that could not be used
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
    whiten: bool = False,
    held_spread: HeldSpread = "typical",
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
    whiten : bool, optional
        Generalised least squares, as ``calibrate(..., whiten=True)``: each image's
        residuals whitened by the model of their spatial correlation estimated from its
        own robust fit (outliers left out), and the joint fit minimises the sum of the
        whitened images' squares; its covariance is the sandwich of the whitened
        residuals. Images with nothing to whiten keep their robust loss. Default False.
    held_spread : "typical", mapping of str to float, or None, optional
        As for ``calibrate``: every image's covariance widened by the held parameters'
        spread through the joint estimate's sensitivity to them (the held values are the
        same for every image, so their effect on the shared parameters adds up over the
        images). Unlike ``calibrate`` it is the prior's ``S diag(τ²) Sᵀ``, added to the
        plain sandwich: what the residuals reveal of the held terms is not used
        (``held_offset`` empty). Default ``"typical"``.

    Returns
    -------
    ManyCalibrationResult
        Per-image results (cameras, marginal covariances) and the joint report.

    Raises
    ------
    InvalidTypeError, InvalidInputError
        As ``calibrate`` for any field; also fields of different sizes, unknown
        ``shared`` names, per-image sequences of the wrong length, no fields, a
        ``whiten`` that is not a bool.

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
    if not isinstance(whiten, bool):
        raise InvalidTypeError(f"whiten must be a bool; got {whiten!r}")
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
    spread = check_held_spread(held_spread, setups[0].problem)
    # 1. every image on its own: the starts, the priors' weights
    singles: list[Fitted | None] = []
    for setup in setups:
        starts = best_starts(setup) if setup.samples.count * 2 > setup.problem.size else []
        single = solve_image(setup, starts)[1] if starts else None
        if whiten and single is not None:
            from .whitening import whitened  # scipy: imported when asked for

            single = whitened(setup, single)
        singles.append(single)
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
    layout = Layout(shared_index, local_index, len(used))
    fitted = [singles[i] for i in used]
    fits = tuple(f.fit for f in fitted if f is not None)
    own = setups[0].problem.own
    shared_terms = tuple(t for t in setups[0].fit.priors if _prior_on(t, names, own))
    local_terms = tuple(t for t in setups[0].fit.priors if not _prior_on(t, names, own))
    fits = tuple(_local_priors(fit, local_terms) for fit in fits)
    shared_weight = _shared_prior_weights(shared_terms, fitted) if shared_terms else None
    joint = Joint(fits, layout, shared_terms, shared_weight)
    z0 = layout.pack([f.theta for f in fitted if f is not None])
    low, high = (joint_bounds(b, layout) for b in setups[0].problem.bounds())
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
    assert isinstance(point, JointPoint)
    covariances, determined = joint_covariance(joint, point)
    hessians = frame_hessians(joint, point)
    widenings = _held_widenings(joint, point, solution.theta, spread, determined)
    results: list[CalibrationResult | None] = [None] * count
    warnings: list[str] = [f"field {i}: left out (no usable start)" for i in left_out]
    ok = solution.status > 0 and determined and math.isfinite(point.cost)
    nfev = solution.nfev + sum(f.nfev for f in fitted if f is not None)
    for k, i in enumerate(used):
        setup = setups[i]
        theta = layout.theta(solution.theta, k)
        image_point = point.points[k]
        widening = widenings[k]
        covariance = covariances[k] + widening.covariance
        covariance.setflags(write=False)
        stderr = standard_errors(setup.plugin, setup.problem, theta, covariance)
        camera = setup.problem.camera(theta)
        correlation = correlation_matrix(covariance)
        correlation.setflags(write=False)
        single = fitted[k]
        assert single is not None
        gls = whiten and hasattr(single.fit.plugin, "whitening")  # WhitenedCalibration
        if gls:  # the plain residuals at the estimate (the cost, the diagnostics read them)
            image_point = setup.fit.evaluate(theta, jacobian=True)
        uncertainty = dataclasses.replace(single.uncertainty, covariance=covariance)
        joint_fitted = dataclasses.replace(
            single, theta=theta, point=image_point, uncertainty=uncertainty
        )
        image_warnings = diagnose(
            setup, joint_fitted, camera, stderr, correlation, check_model=False
        )
        warnings += [f"field {i}: {w}" for w in image_warnings]
        message = solution.message if ok else f"joint fit failed: {solution.message}"
        if gls:
            message += f"; whitened: {single.fit.plugin.whitening.describe()}"  # type: ignore[attr-defined]
        elif whiten:
            message += "; not whitened (nothing to whiten: no correlation, or an exact fit)"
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
            held_spread=widening.spread,
            held_sensitivity=widening.sensitivity,
            held_covariance=widening.covariance,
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


def _held_widenings(
    joint: Joint, point: JointPoint, z: F64, spread: Mapping[str, float], determined: bool
) -> list[HeldWidening]:
    """Each image's share of the held parameters' widening of the joint estimate.

    The joint sensitivity ``S = −H⁻¹ C`` (``C`` the images' ``Jᵀ W J_h`` laid out over
    ``z``: the shared rows summed over the images) by the Schur complement of the block
    system, one column per held parameter; each image's rows give its widening.
    """
    layout = joint.layout
    size = len(joint.fits[0].problem.names)
    system = point.system() if spread and determined else None
    if system is None:
        return [HeldWidening.none(size) for _ in joint.fits]
    names = tuple(spread)
    thetas = [layout.theta(z, k) for k in range(layout.count)]
    crosses = [held_cross(fit, t, names) for fit, t in zip(joint.fits, thetas, strict=True)]
    si, li = layout.shared_index, layout.local_index
    columns = []
    for j in range(len(names)):
        gs = np.sum([c[si, j] for c in crosses], axis=0)
        gl = np.array([c[li, j] for c in crosses]).reshape(layout.count, layout.local)
        step = dataclasses.replace(system, gs=gs, gl=gl).solve(0.0, np.ones(layout.size, bool))
        if step is None:  # H δ = −C: the step is S's column
            return [HeldWidening.none(size) for _ in joint.fits]
        columns.append(step)
    sensitivity = np.array(columns).T  # (Z, K)
    return [
        widening_of(np.array([layout.theta(c, k) for c in sensitivity.T]).T, spread)
        for k in range(layout.count)
    ]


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
