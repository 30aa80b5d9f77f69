"""The calibration driver: validate, sample, start, solve, report."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, check_finite, check_unit_interval
from ..cameras import MODELS, Camera, IntrinsicCamera, Pinhole, model_class
from ..errors import InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField, check_field
from .base import ModelCalibration
from .equirectangular import EquirectangularCalibration
from .pinhole import PinholeCalibration
from .problem import F64, Problem, robust_cost
from .result import CalibrationResult, covariance_of, failure, standard_errors
from .samples import make_samples
from .unified import UnifiedCalibration

__all__ = [
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "Loss",
    "calibratable_models",
    "calibrate",
    "calibration_for",
]

Loss = Literal["linear", "huber", "soft_l1", "cauchy", "arctan"]

#: Default number of pixels the residuals are computed on (a regular grid).
DEFAULT_MAX_PIXELS = 4096
#: Default angle error (radians) at which the robust loss starts to down-weight.
DEFAULT_LOSS_SCALE = math.radians(3.0)

_LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")
#: Termination tolerances of the solver (scipy's ftol, xtol, gtol).
_TOLERANCE = 1e-10

#: The models with an analytic plugin; every other calibratable model uses the generic one.
_PLUGINS: dict[type[IntrinsicCamera], ModelCalibration] = {
    p.model: p
    for p in (PinholeCalibration(), UnifiedCalibration(), EquirectangularCalibration())
    if p.model is not None
}
_GENERIC = ModelCalibration()
#: Local solves of the generic plugin, from its best-scoring starts (the lowest cost wins):
#: its starts are not closed-form, and the cost of a start does not tell its basin.
_GENERIC_SOLVES = 3
#: A fit whose residuals are this small (radians, RMS) ends the search over starts.
_EXACT_FIT = 1e-10


def _solves(plugin: ModelCalibration) -> int:
    """How many starts the local solver runs from."""
    return _GENERIC_SOLVES if plugin is _GENERIC else 1


def calibration_for(model: type[Camera]) -> ModelCalibration:
    """The plugin that fits ``model``: its own, or the generic one."""
    if not (isinstance(model, type) and issubclass(model, IntrinsicCamera)):
        raise InvalidInputError(
            f"{getattr(model, '__name__', model)} cannot be calibrated: only models with "
            f"focal lengths and a principal point can ({', '.join(calibratable_models())})"
        )
    return _PLUGINS.get(model, _GENERIC)


def calibratable_models() -> tuple[str, ...]:
    """Registered models ``calibrate`` fits (those with focal lengths and a principal point)."""
    return tuple(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))


def _check_weights(name: str, value: ArrayLike | None, shape: tuple[int, ...]) -> F64 | None:
    if value is None:
        return None
    w = as_float_array(name, value)
    if w.shape != shape:
        raise InvalidInputError(f"{name} must have the field's shape {shape}; got {w.shape}")
    if not np.isfinite(w).all():
        raise InvalidInputError(
            f"{name} must be finite; got {int((~np.isfinite(w)).sum())} non-finite"
        )
    if (w < 0).any():
        raise InvalidInputError(f"{name} must be ≥ 0; got values down to {float(w.min()):g}")
    out: F64 = w.astype(np.float64, copy=False)
    return out


def _check_mask(value: ArrayLike | None, shape: tuple[int, ...]) -> NDArray[np.bool_] | None:
    from .._checks import check_mask

    return None if value is None else check_mask("mask", value, shape)


def _check_model(model: object) -> type[IntrinsicCamera]:
    cls = MODELS.get(model) if isinstance(model, str) else None
    if cls is None or not issubclass(cls, IntrinsicCamera):
        raise InvalidInputError(
            f"model must be one of {calibratable_models()} (models with focal lengths and a "
            f"principal point); got {model!r}"
        )
    return cls


def _check_initial(
    initial: object, cls: type[IntrinsicCamera], field: PerspectiveField
) -> IntrinsicCamera | None:
    if initial is None:
        return None
    if not isinstance(initial, Camera):
        raise InvalidTypeError(f"initial must be a pfields camera; got {type(initial).__name__}")
    allowed = [model_class(m) for m in (cls.model, *cls.special_cases)]
    if not isinstance(initial, IntrinsicCamera) or type(initial) not in allowed:
        names = " or ".join(c.__name__ for c in allowed)
        raise InvalidInputError(
            f"initial must be a {names} camera to start a {cls.model} fit; "
            f"got {type(initial).__name__}"
        )
    if (initial.height, initial.width) != field.shape:
        raise InvalidInputError(
            f"initial camera is {initial.width}×{initial.height} but the field is "
            f"{field.shape[1]}×{field.shape[0]} (W×H)"
        )
    return initial


def _own_parameters(
    cls: type[IntrinsicCamera], estimate: Sequence[str] | None, initial: Camera | None
) -> tuple[tuple[str, ...], dict[str, float]]:
    """The model's own parameters to estimate, and the values of the others."""
    names = [p.name for p in cls.parameters]
    if estimate is None:
        chosen = [p.name for p in cls.parameters if p.estimated]
    else:
        if isinstance(estimate, str):
            raise InvalidTypeError(f"estimate must be a sequence of names; got {estimate!r}")
        chosen = list(estimate)
        unknown = sorted(set(chosen) - set(names))
        if unknown:
            raise InvalidInputError(
                f"estimate names {unknown}, which a {cls.model} camera does not have; its own "
                f"parameters are {names or 'none'}"
            )
    own = tuple(n for n in names if n in chosen)
    fixed = {
        p.name: float(getattr(initial, p.name, p.default)) if initial is not None else p.default
        for p in cls.parameters
        if p.name not in own
    }
    return own, fixed


def calibrate(
    field: PerspectiveField,
    model: str = Pinhole.model,
    *,
    estimate: Sequence[str] | None = None,
    estimate_principal_point: bool = True,
    separate_focals: bool = False,
    weights: ArrayLike | None = None,
    mask: ArrayLike | None = None,
    loss: Loss = "huber",
    loss_scale: float = DEFAULT_LOSS_SCALE,
    initial: Camera | None = None,
    max_pixels: int | None = DEFAULT_MAX_PIXELS,
    up_weight: float = 0.5,
    max_iterations: int = 200,
) -> CalibrationResult:
    """Estimate a camera from its Perspective Field.

    Parameters
    ----------
    field : PerspectiveField
        An image field: ``up (H, W, 2)``, ``latitude (H, W)`` in radians, ``valid``.
        float32 or float64 (the fit runs in float64).
    model : str, optional
        The camera model to fit: any registered model with focal lengths and a principal
        point ([`calibratable_models`][pfields.calibration.solve.calibratable_models]:
        ``"pinhole"``, ``"unified"``,
        ``"equirectangular"``, ...). Default ``"pinhole"``.
    estimate : sequence of str, optional
        The model's own parameters to estimate (e.g. ``("xi",)`` for ``"unified"``);
        the others are held at ``initial``'s values or their defaults. Default: those the
        model marks as estimated (``pfields.cameras.Parameter.estimated``).
    estimate_principal_point : bool, optional
        Estimate ``cx, cy`` (default). When False they are held at ``initial``'s
        principal point, or at the image centre ``(W/2, H/2)`` (the "no centre shift"
        variant). Parameters a model's field does not determine (its
        ``gauge_parameters``, e.g. ``cx`` of ``"equirectangular"``: a shift of it is a
        turn about the vertical axis) are never estimated.
    separate_focals : bool, optional
        Estimate ``fx`` and ``fy`` separately (default: one focal, square pixels).
    weights : array_like, shape (H, W), optional
        Per-pixel weights ``≥ 0`` (e.g. a network's confidences), normalised to mean 1
        over the used pixels; pixels of weight 0 are not used.
    mask : array_like of bool, shape (H, W), optional
        Use only pixels where True (and valid).
    loss : {"huber", "linear", "soft_l1", "cauchy", "arctan"}, optional
        Robust loss of ``scipy.optimize.least_squares`` (default Huber).
    loss_scale : float, optional
        Angle error in radians where the robust loss starts to down-weight (scipy's
        ``f_scale``; default 3°). Ignored for ``loss="linear"``.
    initial : Camera, optional
        Start here instead of the closed-form initialisation (e.g. a network's guess): a
        camera of the fitted model, or of one of its special cases (a Pinhole may start a
        unified fit, ξ = 0). Same size as the field.
    max_pixels : int or None, optional
        Residuals are computed on a regular grid of at most this many usable pixels
        (every ``s``-th row and column, starting at ``s // 2``; ``s`` is the first
        stride, counting up from ``⌊√(n / max_pixels)⌋`` for ``n`` usable pixels, whose
        grid holds at most ``max_pixels`` usable pixels); None uses every usable pixel.
    up_weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up-vector residuals against the
        latitude residuals (``1 − λ``), as in the paper's loss (0.5).
    max_iterations : int, optional
        Cap on residual evaluations, per parameter (scipy's ``max_nfev / P``).

    Returns
    -------
    CalibrationResult
        The camera, convergence report, cost, covariance and standard errors.
        Non-convergence and fields with too few usable pixels give
        ``success = False`` with a message, never an exception.

    Raises
    ------
    InvalidTypeError
        ``field`` is not a PerspectiveField, ``mask`` not boolean, ``initial`` not a
        camera of the fitted model.
    InvalidInputError
        Unknown ``model``, ``loss`` or ``estimate`` names, shapes that do not match the
        field, negative or non-finite weights, ``up_weight`` outside ``[0, 1]``, bad
        ``max_pixels``.

    Notes
    -----
    Residuals, two per sampled pixel ``i`` of weight ``w_i``:
    ``√(2λ w_i) · ∠(u_i, û_i)`` (signed angle between the observed and predicted up
    vectors) and ``√(2(1−λ) w_i) · (φ̂_i − φ_i)``; at ``λ = 0.5`` each is an angle
    error in radians. Unknowns: roll, pitch (unbounded, mapped back to
    ``pitch ∈ [−π/2, π/2]``), log focal, ``cx, cy`` and the model's own parameters
    (bounded by their domains).

    Each model is fitted by its calibration plugin
    ([`calibration_for`][pfields.calibration.solve.calibration_for]): the
    pinhole, unified and equirectangular models have closed-form residuals and an
    analytic Jacobian (tested against the generic route and finite differences); any
    other model gets the generic plugin, whose residuals are the camera's own fields
    and whose Jacobian is a central difference.

    The pinhole's start is the best (lowest robust cost) of: the latitude closed form
    (the image of the absolute conic and the horizon line from one linear system, exact
    on clean fields, principal point included), the vertical vanishing point (the
    least-squares meeting point of the up lines, SVD) with the focal fitted to the
    latitudes, and the paper's heuristic. Unified fits start from the pinhole estimate
    for several ξ; equirectangular fits solve ``sin φ = r·a`` for ``a`` on a grid of
    focals; the generic plugin tries both kinds. See ``docs/calibration.md``.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023.

    Examples
    --------
    >>> import math, pfields as pf
    >>> cam = pf.Pinhole.from_degrees(320, 240, vfov_deg=70, roll_deg=10, pitch_deg=-20,
    ...                               cx=150.0, cy=130.0)
    >>> res = pf.calibrate(pf.perspective_field(cam))
    >>> res.success, round(math.degrees(res.camera.pitch), 6), round(res.camera.cx, 6)
    (True, -20.0, 150.0)
    """
    from scipy.optimize import least_squares

    start = time.perf_counter()
    f = check_field(field, image=True)
    cls = _check_model(model)
    if not isinstance(loss, str) or loss not in _LOSSES:
        raise InvalidInputError(f"loss must be one of {_LOSSES}; got {loss!r}")
    scale = check_finite("loss_scale", loss_scale)
    if scale <= 0:
        raise InvalidInputError(f"loss_scale must be > 0 radians; got {scale:g}")
    lam = check_unit_interval("up_weight", up_weight)
    if max_pixels is not None and (
        isinstance(max_pixels, bool) or not isinstance(max_pixels, int) or max_pixels < 1
    ):
        raise InvalidInputError(f"max_pixels must be a positive int or None; got {max_pixels!r}")
    if (
        isinstance(max_iterations, bool)
        or not isinstance(max_iterations, int)
        or max_iterations < 1
    ):
        raise InvalidInputError(f"max_iterations must be a positive int; got {max_iterations!r}")
    for flag, value in (
        ("estimate_principal_point", estimate_principal_point),
        ("separate_focals", separate_focals),
    ):
        if not isinstance(value, bool | np.bool_):
            raise InvalidTypeError(f"{flag} must be a bool; got {type(value).__name__}")
    w = _check_weights("weights", weights, f.shape)
    m = _check_mask(mask, f.shape)
    guess = _check_initial(initial, cls, f)
    own, fixed = _own_parameters(cls, estimate, guess)
    h, wd = f.shape
    if guess is not None:
        cx0, cy0 = float(guess.cx), float(guess.cy)
    else:
        cx0, cy0 = wd / 2.0, h / 2.0
    problem = Problem(
        model=cls,
        width=wd,
        height=h,
        separate_focals=bool(separate_focals),
        estimate_cx=bool(estimate_principal_point) and "cx" not in cls.gauge_parameters,
        estimate_cy=bool(estimate_principal_point) and "cy" not in cls.gauge_parameters,
        cx=cx0,
        cy=cy0,
        own=own,
        fixed=fixed,
    )
    plugin = calibration_for(cls)
    samples = make_samples(f, w, m, max_pixels, lam)
    n = samples.count
    if n == 0:
        return failure(
            problem,
            "no usable pixels: the field is invalid everywhere (or masked / zero weight)",
            start,
            pixel_count=0,
            initial=guess,
        )
    if 2 * n < problem.size + 1:
        return failure(
            problem,
            f"too few usable pixels ({n}) to estimate {problem.size} parameters",
            start,
            pixel_count=n,
            initial=guess,
        )

    low, high = problem.bounds()
    if guess is not None:
        theta0 = problem.pack_camera(guess)
    else:
        with np.errstate(all="ignore"):  # degenerate candidates are dropped, not reported
            starts = plugin.candidates(problem, samples, loss, scale)
            scored = []
            for candidate in starts:
                theta = np.clip(candidate, low, high)  # inside the parameters' domains
                cost = robust_cost(plugin.residuals(problem, samples, theta)[0], loss, scale)
                if math.isfinite(cost):
                    scored.append((cost, theta))
        scored.sort(key=lambda item: item[0])
        if not scored:
            return failure(
                problem,
                "no initial guess: the field is degenerate (e.g. constant latitude)",
                start,
                pixel_count=n,
                initial=None,
            )
    tries = [theta0] if guess is not None else [t for _, t in scored[: _solves(plugin)]]

    def fun(theta: F64) -> F64:
        return plugin.residuals(problem, samples, theta)[0]

    def jac(theta: F64) -> F64:
        return cast(F64, plugin.residuals(problem, samples, theta, jacobian=True)[1])

    solution, theta0 = None, tries[0]
    for start_theta in tries:  # the generic plugin: its best starts, the lowest cost wins
        with np.errstate(all="ignore"):
            trial = least_squares(
                fun,
                np.clip(start_theta, low, high),
                jac=jac,
                bounds=(low, high),
                method="trf",
                loss=loss,
                f_scale=scale,
                x_scale="jac",
                ftol=_TOLERANCE,
                xtol=_TOLERANCE,
                gtol=_TOLERANCE,
                max_nfev=max_iterations * problem.size,
            )
        if solution is None or (math.isfinite(trial.cost) and trial.cost < solution.cost):
            solution, theta0 = trial, start_theta
        if solution.cost <= _EXACT_FIT**2 * n:
            break
    assert solution is not None
    try:
        initial_camera = problem.camera(np.clip(theta0, low, high))
    except PFieldsError as error:  # a start outside the model's domain
        return failure(problem, f"no initial guess: {error}", start, pixel_count=n, initial=None)
    theta = np.asarray(solution.x, dtype=np.float64)
    finite = bool(np.isfinite(theta).all()) and math.isfinite(float(solution.cost))
    if not finite:
        return failure(
            problem,
            "the solver diverged to non-finite parameters",
            start,
            pixel_count=n,
            initial=initial_camera,
        )
    covariance, determined = covariance_of(
        np.asarray(solution.jac), float(solution.cost), problem.size
    )
    covariance.setflags(write=False)
    try:
        camera = problem.camera(theta)
        stderr = standard_errors(plugin, problem, theta, covariance)
    except PFieldsError as error:  # the solver left the model's domain
        return failure(
            problem,
            f"the solution is not a valid {cls.model} camera: {error}",
            start,
            pixel_count=n,
            initial=initial_camera,
        )
    message = str(solution.message)
    success = bool(solution.status > 0) and determined
    if solution.status <= 0:
        message = f"did not converge: {message}"
    if not determined:
        message += "; the field does not determine every parameter (singular Jacobian)"
    cost = robust_cost(np.asarray(solution.fun), loss, scale)
    return CalibrationResult(
        camera=camera,
        success=success,
        message=message,
        cost=cost,
        iterations=int(solution.njev if solution.njev is not None else solution.nfev),
        nfev=int(solution.nfev),
        covariance=covariance,
        parameter_names=problem.names,
        stderr=stderr,
        pixel_count=n,
        initial_camera=initial_camera,
        elapsed=time.perf_counter() - start,
    )
