"""Setting up the calibration of one field: validation, the problem, the start, the solve.

``calibrate`` and ``calibrate_many`` share these steps:
``prepare`` validates the arguments and builds the
``Setup`` (problem, plugin, samples, least-squares fit),
``best_starts`` finds the starts and
``solve_image`` solves from them (the lowest cost wins; then again with the priors
weighted).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, check_finite, check_unit_interval
from ..cameras import MODELS, Camera, IntrinsicCamera, model_class
from ..errors import InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField, check_field
from .base import ModelCalibration
from .fit import ImageFit, ImagePoint, Uncertainty
from .plugins import calibratable_models, calibration_for
from .priors import Prior, check_priors
from .problem import F64, Problem, Samples, robust_cost
from .samples import make_samples, thin_grid
from .solver import Solution
from .warm import seed_warm

__all__ = [
    "CONSTANT_FIELD",
    "DEFAULT_LOSS",
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "EXACT_FIT",
    "LOSSES",
    "ROUNDING_FIT",
    "TOLERANCE",
    "Budget",
    "Fitted",
    "Loss",
    "Setup",
    "best_starts",
    "is_constant",
    "prepare",
    "solve_image",
    "usable",
]

Loss = Literal["linear", "huber", "soft_l1", "cauchy", "arctan"]

#: Default number of pixels the residuals are computed on (a regular grid).
DEFAULT_MAX_PIXELS = 4096
#: Default angle error (radians) at which the robust loss starts to down-weight.
DEFAULT_LOSS_SCALE = math.radians(3.0)
#: Default robust loss: redescending, so that gross errors bounded on one side (an
#: outlier's latitude lies in [−90°, 90°], skewed unless the true latitude is 0) do not
#: pull the estimate (Huber's bounded pull does, by ~0.1σ on the benchmark).
DEFAULT_LOSS: Loss = "cauchy"

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")
#: Termination tolerances of the solver (ftol, xtol, gtol).
TOLERANCE = 1e-10
#: Grids of more than this many pixels are first fitted on the default grid (a start).
_COARSE_ABOVE = 2 * DEFAULT_MAX_PIXELS
#: The generic route (no closed-form plugin) scores its starts and solves from them first
#: on a grid of at most this many pixels, when the residual grid has more than twice as
#: many: on a clean field that fit is already exact, and on a noisy one the solves of the
#: finer grids start next to their minimum (coarse to fine).
START_PIXELS = 512
#: The generic route's start grid's loss: soft (its scale ``START_LOSS_SCALE`` times the
#: fit's), so that a start many degrees off converges as fast as least squares, while gross
#: outliers still pull little; the fine grids then solve with the fit's own loss. (The
#: analytic plugins' one start solves the fit's own loss on the start grid.)
START_LOSS = "soft_l1"
START_LOSS_SCALE = 10.0
#: Evaluations each start gets on the start grid before the best one goes on (``_race``).
RACE = 25
#: The most the damping falls per accepted step in the race (``solver``; Nielsen's 1/3
#: elsewhere): a valley of nearly degenerate lens terms is crawled along for fewer steps,
#: and a damping raised by a first step that overshot (pixels turned invisible) is back at
#: the Gauss–Newton step within a few accepted steps.
RACE_DAMPING_FALL = 0.01
#: A raced start whose residuals' RMS (radians) is below this is in the basin of an exact
#: fit: the race ends and it goes on (noisy fields never get there; their race runs on).
BASIN_RMS = 1e-3
#: Raced solutions that agree within this relative difference are one (``distinct_solutions``).
SAME_SOLUTION = 1e-6
#: A fit whose residuals are this small (radians, RMS) ends the search over starts.
EXACT_FIT = 1e-10
#: Residuals this small (radians, RMS) are rounding: a solve stops there as converged
#: (instead of following a flat valley of the cost, e.g. a model near its special case).
ROUNDING_FIT = 1e-12
#: A field whose up vectors and latitudes vary by at most this much (radians) is constant:
#: it determines no focal length (a camera of the domain, focal ≤ 1e12 pixels, changes its
#: field by about 1e-12 rad a pixel or more where it changes it at all).
CONSTANT_FIELD = 1e-13


def is_constant(samples: Samples) -> bool:
    """Whether the samples' up vectors and latitudes are all equal, to ``CONSTANT_FIELD``."""
    if samples.count == 0:
        return True
    # the up components as contiguous rows (``Samples.up_x``, kept for the residuals): NumPy's
    # reduction over the first axis of the ``(N, 2)`` array is a strided loop, ~50× slower
    spread = max(float(np.ptp(s)) for s in (samples.latitude, samples.up_x, samples.up_y))
    return spread <= CONSTANT_FIELD


@dataclasses.dataclass
class Budget:
    """The solver iterations one call may spend (``max_iterations``) and what it spent.

    Every solve of the call — the coarse pass, each start, the refit with the priors, the
    model check's fits — draws on it, so ``max_iterations`` bounds the whole call's work:
    each iteration evaluates the residuals once (``nfev``), and at most once their Jacobian
    (``njev``; analytic, or ``2P`` more evaluations by central differences).
    """

    limit: int
    nfev: int = 0
    njev: int = 0

    @property
    def remaining(self) -> int:
        """Iterations left (``≥ 0``)."""
        return max(0, self.limit - self.nfev)

    def spend(self, solution: Solution) -> Solution:
        """Count a solve's evaluations; returns it."""
        self.nfev += solution.nfev
        self.njev += solution.njev
        return solution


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


def _check_positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InvalidInputError(f"{name} must be a positive int; got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class Setup:
    """A validated calibration of one field: what is fitted, on which pixels, how.

    Attributes
    ----------
    field : PerspectiveField
    problem : Problem
    plugin : ModelCalibration
    samples : Samples
        The residual grid.
    coarse : Samples or None
        A thinning of ``samples`` to the default grid's size, to find a start (and run the
        model check) cheaply when ``samples`` is much larger.
    coarse_index : ndarray of int or None
        The indices of ``coarse`` in ``samples``.
    start : Samples or None
        A thinning of ``samples`` to ``START_PIXELS`` (plugins that are
        ``coarse_to_fine``): where the starts are first solved (and, for the generic
        route, scored).
    guess : IntrinsicCamera or None
        ``initial``.
    fit : ImageFit
        The least-squares problem (its priors not yet weighted).
    budget : Budget
        The residual evaluations the call may still spend, over all its solves.
    chosen : list of ndarray
        The starts ``best_starts`` chose (``initial``, or the best candidates), before the
        coarser grids refined them: where the solver started.
    """

    field: PerspectiveField
    problem: Problem
    plugin: ModelCalibration
    samples: Samples
    coarse: Samples | None
    coarse_index: NDArray[np.intp] | None
    guess: IntrinsicCamera | None
    fit: ImageFit
    budget: Budget
    start: Samples | None = None
    chosen: list[F64] = dataclasses.field(default_factory=list, compare=False)

    @property
    def priors(self) -> dict[str, tuple[float, float]]:
        """The priors as given, ``name → (mean, sigma)``."""
        return {t.name: (t.mean, t.sigma) for t in self.fit.priors}


def prepare(
    field: PerspectiveField,
    model: str,
    *,
    estimate: Sequence[str] | None,
    estimate_principal_point: bool,
    separate_focals: bool,
    weights: ArrayLike | None,
    mask: ArrayLike | None,
    loss: str,
    loss_scale: float,
    initial: Camera | None,
    max_pixels: int | None,
    up_weight: float,
    max_iterations: int,
    priors: Mapping[str, Prior] | None,
) -> Setup:
    """Validate the arguments of ``calibrate`` and set up the problem (raises on bad input)."""
    f = check_field(field, image=True)
    cls = _check_model(model)
    if not isinstance(loss, str):
        raise InvalidTypeError(f"loss must be one of {LOSSES} (a str); got {type(loss).__name__}")
    if loss not in LOSSES:
        raise InvalidInputError(f"loss must be one of {LOSSES}; got {loss!r}")
    scale = check_finite("loss_scale", loss_scale)
    if scale <= 0:
        raise InvalidInputError(f"loss_scale must be > 0 radians; got {scale:g}")
    lam = check_unit_interval("up_weight", up_weight)
    if max_pixels is not None:
        _check_positive_int("max_pixels", max_pixels)
    _check_positive_int("max_iterations", max_iterations)
    w = _check_weights("weights", weights, f.shape)
    m = _check_mask(mask, f.shape)
    guess = _check_initial(initial, cls, f)
    own, fixed = _own_parameters(cls, estimate, guess)
    h, wd = f.shape
    if guess is not None:
        cx0, cy0 = float(guess.cx), float(guess.cy)
    else:
        cx0, cy0 = wd / 2.0, h / 2.0
    problem = Problem.of(
        cls,
        wd,
        h,
        separate_focals=separate_focals,
        estimate_principal_point=estimate_principal_point,
        cx=cx0,
        cy=cy0,
        own=own,
        fixed=fixed,
    )
    terms = check_priors(priors, problem)
    plugin = calibration_for(cls)
    samples = make_samples(f, w, m, max_pixels, lam)
    coarse, index = None, None
    if samples.count > _COARSE_ABOVE:
        coarse, index = thin_grid(samples, DEFAULT_MAX_PIXELS)
    start = None
    if plugin.coarse_to_fine and samples.count > 2 * START_PIXELS and samples.grid is not None:
        start = thin_grid(samples, START_PIXELS)[0]
    fit = ImageFit(problem, plugin, samples, loss, scale, terms)
    return Setup(
        f, problem, plugin, samples, coarse, index, guess, fit, Budget(max_iterations), start
    )


def best_starts(setup: Setup) -> list[F64]:
    """The starts of the solve: ``initial``, or the plugin's candidates of lowest cost.

    A plugin runs from its ``solves`` best-scoring candidates
    ([`ModelCalibration.solves`][pfields.calibration.base.ModelCalibration]).
    The candidates are scored on the coarsest grid there is (``start``, else ``coarse``,
    else the samples). Each chosen start is then solved on the coarser grids in turn
    (``start``, then ``coarse``): on ``start`` they race (``_race``): the winner alone goes
    on when it is in an exact fit's basin, else every raced start does. Empty when no
    candidate has a finite cost.
    """
    problem, plugin = setup.problem, setup.plugin
    levels = [g for g in (setup.start, setup.coarse) if g is not None]
    samples = levels[0] if levels else setup.samples
    if plugin.analytic:  # closed-form starts, scored where the fits are decided
        samples = setup.coarse if setup.coarse is not None else setup.samples
    fit = setup.fit
    if setup.guess is not None:
        chosen = [problem.pack_camera(setup.guess)]
    else:
        with np.errstate(all="ignore"):  # degenerate candidates are dropped, not reported
            scored = []
            for theta in plugin.candidates(problem, samples, fit.loss, fit.scale):
                cost = robust_cost(
                    plugin.start_residuals(problem, samples, theta), fit.loss, fit.scale
                )
                if math.isfinite(cost):
                    scored.append((cost, theta))
        scored.sort(key=lambda item: item[0])
        chosen = [theta for _, theta in scored[: plugin.solves]]
    low, high = problem.bounds()
    starts = [np.clip(theta0, low, high) for theta0 in chosen]
    setup.chosen[:] = [theta.copy() for theta in starts]
    finer = [*levels[1:], setup.samples][: len(levels)]
    for level, next_level in zip(levels, finer, strict=True):
        coarse = dataclasses.replace(fit, samples=level, priors=())
        if level is setup.start:
            loss = START_LOSS if fit.loss != "linear" else "linear"
            scale = START_LOSS_SCALE * fit.scale
            if plugin.analytic:
                # one closed-form start near its basin: the fit's own problem on the
                # thinning (a soft loss's minimum of a noisy field is pulled by its
                # outliers: the full grid would start 1–2° from its own, 12 evaluations)
                loss, scale = fit.loss, fit.scale
            soft = _race(setup, dataclasses.replace(coarse, loss=loss, scale=scale), starts)
            starts = soft
            if len(starts) == 1:  # the next grid starts where this one ended
                seed_warm(level, next_level, problem.model)
            continue
        for k, theta0 in enumerate(starts):
            if setup.budget.remaining == 0:
                break
            solution = setup.budget.spend(
                coarse.solve(theta0, setup.budget.remaining, TOLERANCE, ROUNDING_FIT)
            )
            if np.isfinite(solution.theta).all() and solution.status >= 0:
                starts[k] = solution.theta
    return starts


def _race(setup: Setup, fit: ImageFit, starts: list[F64]) -> list[F64]:
    """The starts the start grid's solves pick: a short solve from each, then the best on.

    Each start gets ``RACE`` evaluations. A start that fits exactly, or whose residuals fall
    below ``BASIN_RMS`` (the basin of an exact fit), ends the race and is the one start
    returned (continued while it has budget). Otherwise (a noisy field) the raced solutions
    are returned best first, the best continued with what is left of half the remaining
    budget: the fine grid solves each and keeps the lowest cost, since the start grid's
    ranking of noisy fits need not be the fine grid's. A start that crawls (along a boundary
    of the model's domain, where pixels turn invisible) costs ``RACE`` evaluations, not the
    budget.
    """
    share = setup.budget.remaining // 2
    exact = EXACT_FIT**2 * (fit.samples.count)
    raced: list[tuple[float, F64, int]] = []
    basin = False
    for theta0 in starts:
        allowed = min(RACE, share, setup.budget.remaining)
        if allowed <= 0:
            break
        solution = setup.budget.spend(
            fit.solve(theta0, allowed, TOLERANCE, ROUNDING_FIT, damping_fall=RACE_DAMPING_FALL)
        )
        share -= solution.nfev
        if not (np.isfinite(solution.theta).all() and solution.status >= 0):
            continue
        cost = solution.point.cost
        if cost <= exact:
            return [solution.theta]
        raced.append((cost, solution.theta, solution.status))
        if cost <= BASIN_RMS**2 * fit.samples.count:
            basin = True  # converging to an exact fit: no other start can do better
            raced = raced[-1:]
            break
    if not raced:
        return starts[:1]
    raced.sort(key=lambda item: item[0])
    cost, theta, status = raced[0]
    allowed = min(share, setup.budget.remaining)
    if status == 0 and allowed > 0:  # stopped by the race's budget: go on
        solution = setup.budget.spend(
            fit.solve(theta, allowed, TOLERANCE, ROUNDING_FIT, damping_fall=RACE_DAMPING_FALL)
        )
        if np.isfinite(solution.theta).all() and solution.status >= 0:
            theta = solution.theta
    if basin:
        return [theta]
    return distinct_solutions([theta, raced[0][1]], [t for _, t, _ in raced[1:]])


def distinct_solutions(best: list[F64], others: list[F64]) -> list[F64]:
    """``best[0]`` and the ``others`` that are not the same solution as an earlier one.

    Raced starts of a noisy field often end at one point (the same basin): solving each
    again on the finer grid spent the budget three times on one solution (session 33: a
    thin-prism and a rad-tan fit of the bound study ran out of evaluations so). Two
    solutions are the same when every parameter agrees within ``SAME_SOLUTION`` relative
    (of ``max(1, |θ|)``). ``best`` holds the best solution first and any earlier iterate of
    it (the race's, before it was continued); only ``best[0]`` is returned of them.
    """
    kept, seen = [best[0]], list(best)
    for theta in others:
        if not any(
            np.all(np.abs(theta - k) <= SAME_SOLUTION * np.maximum(1.0, np.abs(k))) for k in seen
        ):
            kept.append(theta)
            seen.append(theta)
    return kept


@dataclasses.dataclass(frozen=True)
class Fitted:
    """A solved image: the fit (priors weighted), where it stopped, its uncertainty."""

    fit: ImageFit
    theta: F64
    point: ImagePoint
    uncertainty: Uncertainty
    status: int
    message: str
    nfev: int
    njev: int


def usable(problem: Problem, solution: Solution) -> bool:
    """The solve ended at finite parameters inside the model's domain."""
    if solution.status < 0 or not np.isfinite(solution.theta).all():
        return False
    if not math.isfinite(solution.point.cost):
        return False
    try:
        problem.camera(solution.theta)
    except (ArithmeticError, PFieldsError):
        return False
    return True


def solve_image(setup: Setup, starts: Sequence[F64]) -> tuple[F64, Fitted | None]:
    """Solve from each start, keep the lowest cost, then solve again with the priors weighted.

    The search over starts ends at the first fit whose residuals are below ``EXACT_FIT``
    (RMS, radians). Returns the winning start and its fit; the first start and None when
    every solve diverged (non-finite, or outside the model's domain).
    """
    fit, problem, budget = setup.fit, setup.problem, setup.budget
    n = setup.samples.count
    best: tuple[F64, Solution] | None = None
    for theta0 in starts:
        if budget.remaining == 0:
            break
        trial = budget.spend(fit.solve(theta0, budget.remaining, TOLERANCE, ROUNDING_FIT))
        if not usable(problem, trial):
            continue
        if best is None or trial.point.cost < best[1].point.cost:
            best = (theta0, trial)
        if best[1].point.cost <= EXACT_FIT**2 * n:
            break
    if best is None:
        return starts[0], None
    theta0, solution = best
    point = solution.point
    assert isinstance(point, ImagePoint)
    uncertainty = fit.uncertainty(point)
    status, message = solution.status, solution.message
    if fit.priors and budget.remaining == 0:
        # no iteration left to weigh the priors in: the fit without them, not converged
        status, message = 0, "the evaluation budget is exhausted before the refit with the priors"
    elif fit.priors:
        fit = fit.with_priors(point, uncertainty)
        # from the evaluated point (its data terms are the refit's): no new evaluation
        solution = budget.spend(
            fit.solve(point.theta, budget.remaining, TOLERANCE, ROUNDING_FIT, start=point)
        )
        if not usable(problem, solution):
            return theta0, None
        point = solution.point
        assert isinstance(point, ImagePoint)
        uncertainty = fit.uncertainty(point)
        status, message = solution.status, solution.message
    fitted = Fitted(
        fit, solution.theta, point, uncertainty, status, message, budget.nfev, budget.njev
    )
    return theta0, fitted
