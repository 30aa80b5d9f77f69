"""The calibration driver: validate, sample, start, solve, report."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

from numpy.typing import ArrayLike

from ..cameras import Camera, Pinhole
from ..fields import PerspectiveField
from .diagnostics import diagnose
from .fit import residual_warning
from .held import HeldSpread, HeldWidening, check_held_spread, held_widening
from .plugins import calibratable_models, calibration_for
from .prepare import (
    CONSTANT_FIELD,
    DEFAULT_LOSS,
    DEFAULT_LOSS_SCALE,
    DEFAULT_MAX_PIXELS,
    Fitted,
    Loss,
    Setup,
    best_starts,
    is_constant,
    prepare,
    solve_image,
)
from .priors import Prior
from .result import CalibrationResult, failure, standard_errors
from .uncertainty import condition_number, correlation_matrix, unseparated

__all__ = [
    "DEFAULT_LOSS",
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "Loss",
    "calibratable_models",
    "calibrate",
    "calibration_for",
]


def calibrate(
    field: PerspectiveField,
    model: str = Pinhole.model,
    *,
    estimate: Sequence[str] | None = None,
    estimate_principal_point: bool = True,
    separate_focals: bool = False,
    weights: ArrayLike | None = None,
    mask: ArrayLike | None = None,
    loss: Loss = DEFAULT_LOSS,
    loss_scale: float = DEFAULT_LOSS_SCALE,
    initial: Camera | None = None,
    max_pixels: int | None = DEFAULT_MAX_PIXELS,
    up_weight: float = 0.5,
    max_iterations: int = 200,
    priors: Mapping[str, Prior] | None = None,
    check_model: bool = True,
    whiten: bool = False,
    held_spread: HeldSpread = "typical",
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
    loss : {"cauchy", "huber", "linear", "soft_l1", "arctan"}, optional
        Robust loss (scipy's names and definitions; default Cauchy, ``ρ(z) = log(1 + z)``:
        its influence falls off for gross errors, which Huber's does not, so outliers
        whose errors are skewed do not bias the estimate; see docs/calibration.md).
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
        Grids larger than twice the default are first fitted on the default grid, which
        gives the start.
    up_weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up-vector residuals against the
        latitude residuals (``1 − λ``), as in the paper's loss (0.5).
    max_iterations : int, optional
        Cap on the solver's iterations over the whole call: the coarse pass, every start,
        the refit with the priors and the model check's fits share it. Each iteration
        evaluates the residuals once (``nfev``) and at most once their Jacobian
        (``iterations``; analytic, or ``2P`` more evaluations by central differences for
        ``P`` parameters), so the work is bounded by ``max_iterations`` whatever the
        field. A fit that needs more ends with ``success = False``, "did not converge:
        the evaluation budget is exhausted".
    priors : mapping of str to (float, float), optional
        Gaussian priors ``name → (mean, sigma)`` in the parameter's unit: ``roll``,
        ``pitch``, ``vfov`` (radians), ``focal`` (or ``fx``, ``fy``), ``cx``, ``cy``
        (pixels) and the model's own estimated parameters. Weighted consistently with
        the residuals' spatial correlation
        ([`pfields.calibration.priors`][pfields.calibration.priors]). Default: none.
        A principal-point prior at the image centre with ``sigma = 0.1`` of the size
        helps fields whose principal point is weakly determined (docs/calibration.md).
    check_model : bool, optional
        Test whether the field is better explained by a registered model of which the
        fitted one is a special case (a unified camera for a pinhole fit) and warn when it
        clearly is (default True; a score test, refitted only when it fires).
    whiten : bool, optional
        Refit by generalised least squares: the residuals whitened by a separable model
        of their spatial correlation estimated from the robust fit, outliers (beyond
        4 robust standard deviations) left out
        ([`pfields.calibration.whitening`][pfields.calibration.whitening]). Closer to the
        bound when neighbouring pixels err alike (a network's field); the same fit when
        the residuals are independent. Default False.
    held_spread : "typical", mapping of str to float, or None, optional
        What the model's own parameters the fit holds (``result.held``) may be off by:
        the covariance is widened by their spread ``τ`` through the estimate's
        sensitivity to them, ``Σ + S diag(τ²) Sᵀ``
        ([`pfields.calibration.held`][pfields.calibration.held]; ``result.held_covariance``
        is the widening). ``"typical"`` (default): each held parameter's declared prior or
        the spread of its typical range about the held value; a mapping ``name → τ`` (in
        the parameter's unit) gives them (unnamed held parameters: 0; 0 for one whose
        value you know); None: the plain covariance, the held values taken as exact.

    Returns
    -------
    CalibrationResult
        The camera, convergence report, cost, covariance, standard errors, correlations,
        condition number and warnings. Non-convergence and fields with too few usable
        pixels give ``success = False`` with a message, never an exception.

    Raises
    ------
    InvalidTypeError
        ``field`` is not a PerspectiveField, ``mask`` not boolean, ``initial`` not a
        camera of the fitted model, ``priors`` not a mapping of pairs.
    InvalidInputError
        Unknown ``model``, ``loss``, ``estimate`` or ``priors`` names, shapes that do not
        match the field, negative or non-finite weights, ``up_weight`` outside
        ``[0, 1]``, bad ``max_pixels``, a prior's sigma ``≤ 0``.

    Notes
    -----
    Residuals, two per sampled pixel ``i`` of weight ``w_i``:
    ``√(2λ w_i) · ∠(u_i, û_i)`` (signed angle between the observed and predicted up
    vectors) and ``√(2(1−λ) w_i) · (φ̂_i − φ_i)``; at ``λ = 0.5`` each is an angle
    error in radians. Unknowns: roll, pitch (unbounded, mapped back to
    ``pitch ∈ [−π/2, π/2]``), log focal, ``cx, cy`` and the model's own parameters
    (bounded by their domains). The robust cost is minimised by Levenberg–Marquardt on
    the ``P × P`` normal equations ([`pfields.calibration.solver`][pfields.calibration.solver]).

    Each model is fitted by its calibration plugin
    ([`calibration_for`][pfields.calibration.solve.calibration_for]): the
    pinhole, unified and equirectangular models have closed-form residuals and an
    analytic Jacobian (tested against the generic route and finite differences); any
    other model gets the generic plugin, whose residuals are the camera's own fields
    and whose Jacobian is the implicit derivative of its unprojection
    ([`pfields.calibration.implicit`][pfields.calibration.implicit]). Except for the
    pinhole (its closed-form start is exact on a clean field), the starts are first
    solved on a thinning of the grid to at most 512 pixels (when it has more than
    1,024), then on the full grid.

    The pinhole's start is the best (lowest robust cost) of: the latitude closed form
    (the image of the absolute conic and the horizon line from one linear system, exact
    on clean fields, principal point included), the vertical vanishing point (the
    least-squares meeting point of the up lines, SVD) with the focal fitted to the
    latitudes, and the paper's heuristic. Unified fits start from the pinhole estimate
    for several ξ; equirectangular fits solve ``sin φ = r·a`` for ``a`` on a grid of
    focals; the generic plugin tries both kinds. See ``docs/calibration.md``.

    The covariance is the sandwich of the robust fit with the residuals' spatial
    covariance estimated from the residuals
    ([`pfields.calibration.uncertainty`][pfields.calibration.uncertainty]), widened by the
    held parameters' spread (``held_spread``).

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
    start = time.perf_counter()
    setup = prepare(
        field,
        model,
        estimate=estimate,
        estimate_principal_point=estimate_principal_point,
        separate_focals=separate_focals,
        weights=weights,
        mask=mask,
        loss=loss,
        loss_scale=loss_scale,
        initial=initial,
        max_pixels=max_pixels,
        up_weight=up_weight,
        max_iterations=max_iterations,
        priors=priors,
    )
    problem, samples = setup.problem, setup.samples
    spread = check_held_spread(held_spread, problem)
    n = samples.count
    if n == 0:
        return failure(
            problem,
            "no usable pixels: the field is invalid everywhere (or masked / zero weight)",
            start,
            pixel_count=0,
            initial=setup.guess,
            priors=setup.priors,
        )
    if 2 * n < problem.size + 1:
        return failure(
            problem,
            f"too few usable pixels ({n}) to estimate {problem.size} parameters",
            start,
            pixel_count=n,
            initial=setup.guess,
            priors=setup.priors,
        )
    if is_constant(samples):
        return failure(
            problem,
            f"the field is constant (its up vectors and latitudes vary by at most "
            f"{CONSTANT_FIELD:g} rad over the {n} pixels used): every camera with a long "
            "enough focal length gives it, so it determines neither the focal length nor "
            "the principal point",
            start,
            pixel_count=n,
            initial=setup.guess,
            priors=setup.priors,
        )
    starts = best_starts(setup)
    if not starts:
        return failure(
            problem,
            "no initial guess: the field is degenerate (e.g. constant latitude)",
            start,
            pixel_count=n,
            initial=None,
            priors=setup.priors,
        )
    theta0, fitted = solve_image(setup, starts)
    if whiten and fitted is not None:
        from .whitening import whitened

        fitted = whitened(setup, fitted)
    # where the solver started: the one chosen start (``initial`` or the closed form), not
    # its refinement on a coarser grid; of several, the one whose refinement won
    initial_camera = problem.camera(setup.chosen[0] if len(setup.chosen) == 1 else theta0)
    if fitted is None:
        spent = setup.budget.remaining == 0
        return failure(
            problem,
            f"did not converge: the evaluation budget (max_iterations = {max_iterations}) is "
            "exhausted before a fit of the full grid"
            if spent
            else "the solver diverged (to non-finite parameters or out of the model's domain)",
            start,
            pixel_count=n,
            initial=initial_camera,
            priors=setup.priors,
            iterations=setup.budget.njev,
            nfev=setup.budget.nfev,
        )
    return result_of(
        setup, fitted, initial_camera, start, check_model=check_model, held_spread=spread
    )


def result_of(
    setup: Setup,
    fitted: Fitted,
    initial_camera: Camera | None,
    start: float,
    *,
    check_model: bool,
    held_spread: Mapping[str, float] | None = None,
) -> CalibrationResult:
    """The ``CalibrationResult`` of a solved image, with its diagnostics.

    ``held_spread``: ``τ`` of the held parameters that widen the covariance
    (``held.check_held_spread``; none by default).
    """
    problem, plugin = setup.problem, setup.plugin
    theta = fitted.theta
    unc = fitted.uncertainty
    widening = HeldWidening.none(problem.size)
    if held_spread and unc.determined:
        widening = held_widening(fitted.fit, theta, unc, held_spread, fitted.point.theta)
    covariance = unc.covariance + widening.covariance
    covariance.setflags(write=False)
    stderr = standard_errors(plugin, problem, theta, covariance)
    message = fitted.message
    success = fitted.status > 0 and unc.determined
    if fitted.status <= 0:
        message = f"did not converge: {message}"
    if not unc.determined:
        message += "; the field does not determine every parameter (singular Jacobian)"
    correlation = correlation_matrix(covariance)
    correlation.setflags(write=False)
    camera = problem.camera(theta)
    warnings = diagnose(setup, fitted, camera, stderr, correlation, check_model=check_model)
    large = residual_warning(setup.samples, fitted.point.residuals)
    if large is not None:
        warnings = (large, *warnings)
    if warnings:
        message += "; " + "; ".join(warnings)
    return CalibrationResult(
        camera=camera,
        success=success,
        message=message,
        cost=fitted.point.data_cost,
        iterations=setup.budget.njev,  # the whole call's, the model check's included
        nfev=setup.budget.nfev,
        covariance=covariance,
        parameter_names=problem.names,
        stderr=stderr,
        pixel_count=setup.samples.count,
        initial_camera=initial_camera,
        elapsed=time.perf_counter() - start,
        warnings=warnings,
        condition_number=condition_number(unc.hessian),
        correlation=correlation,
        correlation_length=unc.correlation.length_px,
        effective_pixels=unc.correlation.effective_samples,
        priors=setup.priors,
        unseparated=unseparated(unc.hessian, problem.names),
        held=dict(problem.fixed),
        held_spread=widening.spread,
        held_sensitivity=widening.sensitivity,
        held_covariance=widening.covariance,
        held_offset=widening.offset,
    )
