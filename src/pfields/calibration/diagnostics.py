"""What a calibration result says in words: degenerate views, weak parameters, wrong models.

[`diagnose`][pfields.calibration.diagnostics.diagnose] returns the warnings of
``CalibrationResult.warnings``. The thresholds are stated with each check:

- **horizon not in view**: the fitted camera's latitudes over the used pixels do not change
  sign. Such views determine roll, pitch and the principal point several times less well
  than views of the horizon (docs/calibration.md, the bound by view).
- **vertical vanishing point in the image**: the zenith or nadir projects inside the image;
  around it the up vectors fan out and the roll is determined only by their directions.
- **narrow field of view**: the centred vfov is below ``NARROW_VFOV`` (40°) with the
  principal point estimated: the principal point trades off against roll and pitch.
- **weakly determined**: a standard error above ``WEAK`` (roll, pitch 1°; vfov 2°; the
  principal point 5 % of the size; a focal 10 %).
- **strongly correlated**: two parameters correlated beyond ``STRONG_CORRELATION`` (0.99).
- **not separated**: a combination of the estimated parameters the field does not
  determine at all (``CalibrationResult.unseparated``,
  [`unseparated`][pfields.calibration.uncertainty.unseparated]): the parameters in it, the
  condition number, and what separates them (a prior, or holding one).
- **not significant**: a model's own estimated parameter within 2 standard errors of its
  default (the value where the model is its special case: ``ξ = 0``, a distortion 0).
- **not the model asked for** ([`model_check`][pfields.calibration.diagnostics.model_check]):
  a registered model of which the fitted one is a special case (the unified model for the
  pinhole) explains the field clearly better.
- **correlated over the image**: the residuals' correlation did not fall below 0.05 within
  half the grid, so the standard errors are lower bounds.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import TYPE_CHECKING

import numpy as np

from ..cameras import MODELS, IntrinsicCamera
from ..errors import PFieldsError
from ..fields import perspective_at
from .edge_rays import edge_vfov
from .fit import ImageFit
from .plugins import calibration_for
from .problem import F64, INVISIBLE_RESIDUAL, Problem, Samples
from .samples import thin_grid
from .solver import loss_weights
from .uncertainty import EXACT, condition_number, unseparated

if TYPE_CHECKING:
    from .prepare import Fitted, Setup

__all__ = [
    "MODEL_CHECK_REDUCTION",
    "NARROW_VFOV",
    "SCORE_PIXELS",
    "SIGNIFICANCE",
    "STRONG_CORRELATION",
    "WEAK",
    "diagnose",
    "model_check",
]

#: Centred vfov (radians) below which the principal point is weakly determined.
NARROW_VFOV = math.radians(40.0)
#: Standard errors above which a parameter counts as weakly determined: angles in
#: radians, ``cx``/``cy`` relative to the image size, focals relative to themselves.
WEAK = {"roll": math.radians(1.0), "pitch": math.radians(1.0), "vfov": math.radians(2.0)}
WEAK_PRINCIPAL_POINT = 0.05
WEAK_FOCAL = 0.10
#: Correlation beyond which two parameters are reported as strongly correlated.
STRONG_CORRELATION = 0.99
#: An own parameter is not significant within this many standard errors of its default.
SIGNIFICANCE = 2.0
#: The model check warns when another model lowers the cost by at least this fraction.
MODEL_CHECK_REDUCTION = 0.1
#: The confirming fit of the model check gets this many evaluations per parameter.
_CONFIRM_EVALUATIONS = 20
#: The model check fits at most this many of the models its score test flags.
_CONFIRM_MODELS = 2
#: Confirmed models within this fraction of the lowest cost count as fitting as well.
_SAME_COST = 0.01
#: At most this many samples are used to find the horizon (the camera's own field).
_HORIZON_SAMPLES = 2048
#: The fitted point's residuals give the fitted camera's latitudes (linearised in the
#: solver's last step) when that step moves none by more than this (radians; the linear
#: model's error is then ~1e-6 rad at most, far below what the warnings resolve).
_LINEAR_STEP = 1e-3
#: The score tests run on a thinning of the samples to at most this many pixels (when
#: there are more than twice as many): their statistic is a ratio of costs, whose value
#: does not grow with the pixels, and an evaluation of a lens model's field costs about
#: its fixed overhead below this size.
SCORE_PIXELS = 1024


def diagnose(
    setup: Setup,
    fitted: Fitted,
    camera: IntrinsicCamera,
    stderr: dict[str, float],
    correlation: F64,
    *,
    check_model: bool,
) -> tuple[str, ...]:
    """The warnings of a solved image, in words (see the module docstring)."""
    problem = setup.problem
    out: list[str] = []
    out += _view(setup, fitted, camera, stderr)
    out += _weak(problem, camera, stderr)
    out += _unseparated(problem, fitted)
    out += _correlated(problem, correlation)
    out += _significance(problem, camera, stderr)
    inexact = _inexact(fitted)
    if fitted.uncertainty.correlation.limited and inexact:
        out.append(
            "the residuals are correlated over most of the image (beyond "
            f"{fitted.uncertainty.correlation.length_px:.0f} px): the standard errors are "
            "lower bounds"
        )
    if check_model and inexact:
        out += model_check(setup, fitted)
    return tuple(out)


def _inexact(fitted: Fitted) -> bool:
    """Some residual is above rounding (an exact fit has nothing to diagnose)."""
    return bool(np.abs(fitted.point.influence).max(initial=0.0) > EXACT)


def _deg(value: float) -> str:
    return f"{math.degrees(value):.2g}°"


def _fitted_latitudes(setup: Setup, fitted: Fitted, camera: IntrinsicCamera) -> F64:
    """The fitted camera's latitudes (radians) at the used pixels it sees.

    From the fitted point's own latitude residuals ``r = √w (φ̂ − φ)`` and their Jacobian
    ``J``: ``φ̂ = φ + (r + J Δθ)/√w``, where ``Δθ`` is the solver's last step past its
    evaluated point (``solver._polish``: the same linear model, below the tolerance at
    convergence) — no new unprojection, whose domain search and safeguarded solves cost a
    lens model more than its whole full-grid evaluation. A pixel the camera does not see has
    the residual ``INVISIBLE_RESIDUAL`` and a zero Jacobian row (``φ̂ = φ + π ≥ π/2``:
    beyond every latitude). The camera's own field at (at most ``_HORIZON_SAMPLES`` of) the
    pixels where the residuals do not tell: a latitude weight of 0 (``up_weight = 1``), no
    Jacobian, other samples, or a step that moves a latitude by more than ``_LINEAR_STEP``.
    """
    samples, point = setup.samples, fitted.point
    n = samples.count
    weight = samples.sqrt_latitude
    jacobian = point.jacobian
    if (
        point.residuals.shape == (2 * n,)
        and jacobian is not None
        and jacobian.shape == (2 * n, fitted.theta.shape[0])
        and bool(np.all(weight > 0))
    ):
        with np.errstate(all="ignore"):
            step = jacobian[n:] @ (fitted.theta - point.theta) / weight
            if bool(np.all(np.abs(step) <= _LINEAR_STEP)):
                lat = samples.latitude + point.residuals[n:] / weight + step
                keep = np.isfinite(lat) & (np.abs(lat) < INVISIBLE_RESIDUAL / 2)
                out: F64 = lat[keep]
                return out
    thinned = max(1, n // _HORIZON_SAMPLES)
    with np.errstate(all="ignore"):
        field = perspective_at(camera, samples.xy[::thinned])
    seen: F64 = field.latitude[field.valid].astype(np.float64)
    return seen


def _view(
    setup: Setup, fitted: Fitted, camera: IntrinsicCamera, stderr: dict[str, float]
) -> list[str]:
    out = []
    lat = _fitted_latitudes(setup, fitted, camera)
    if lat.size and (lat.min() > 0 or lat.max() < 0):
        out.append(
            f"the horizon is not in the image (latitudes {_deg(float(lat.min()))} to "
            f"{_deg(float(lat.max()))}): roll, pitch and the principal point are weakly "
            f"determined (roll ± {_deg(stderr['roll'])}, pitch ± {_deg(stderr['pitch'])})"
        )
    a = camera.up_direction
    xy, valid = camera.project(np.stack([a, -a]))
    for k, which in enumerate(("zenith", "nadir")):
        x, y = xy[k]
        if valid[k] and 0 <= x <= camera.width and 0 <= y <= camera.height:
            out.append(
                f"the vertical vanishing point ({which}) is in the image at "
                f"({x:.0f}, {y:.0f}): the roll is weakly determined "
                f"(± {_deg(stderr['roll'])})"
            )
    problem = setup.problem
    vfov = edge_vfov(camera)  # the rays the vfov's standard error unprojected
    if vfov < NARROW_VFOV and (problem.estimate_cx or problem.estimate_cy):
        out.append(
            f"narrow field of view ({_deg(vfov)}): the principal point trades off against "
            "roll and pitch"
        )
    return out


def _weak(problem: Problem, camera: IntrinsicCamera, stderr: dict[str, float]) -> list[str]:
    weak = []
    for name, limit in WEAK.items():
        if stderr[name] > limit:
            weak.append(f"{name} ± {_deg(stderr[name])}")
    for name, size in (("cx", camera.width), ("cy", camera.height)):
        if name in stderr and stderr[name] > WEAK_PRINCIPAL_POINT * size:
            weak.append(f"{name} ± {stderr[name]:.3g} px ({stderr[name] / size:.2g} of the size)")
    for name, value in (("focal", camera.fy), ("fx", camera.fx), ("fy", camera.fy)):
        if name in stderr and stderr[name] > WEAK_FOCAL * value:
            weak.append(f"{name} ± {stderr[name]:.3g} px ({stderr[name] / value:.2g} of it)")
    return [f"weakly determined: {', '.join(weak)}"] if weak else []


def _unseparated(problem: Problem, fitted: Fitted) -> list[str]:
    hessian = fitted.uncertainty.hessian
    names = unseparated(hessian, problem.names)
    if not names:
        return []
    example = names[-1].removeprefix("log_")
    return [
        f"the field does not separate {', '.join(names)} (condition number "
        f"{condition_number(hessian):.2g}): only a combination of them is determined; hold "
        f"some (estimate=..., estimate_principal_point=False) or add priors, e.g. "
        f"priors={{{example!r}: (mean, sigma)}}"
    ]


def _correlated(problem: Problem, correlation: F64) -> list[str]:
    names = problem.names
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            rho = float(correlation[i, j])
            if math.isfinite(rho) and abs(rho) > STRONG_CORRELATION:
                pairs.append((abs(rho), f"{names[i]} and {names[j]} ({rho:+.3f})"))
    if not pairs:
        return []
    pairs.sort(reverse=True)
    text = ", ".join(p for _, p in pairs[:3])
    return [f"strongly correlated: {text}; the field determines their combination better"]


def _significance(problem: Problem, camera: IntrinsicCamera, stderr: dict[str, float]) -> list[str]:
    out = []
    for name in problem.own:
        p = problem.parameter(name)
        value = float(getattr(camera, name))
        error = stderr[name]
        if abs(value - p.default) <= SIGNIFICANCE * error or not math.isfinite(error):
            out.append(
                f"{name} = {value:.3g} ± {error:.2g} is not significant (within "
                f"{SIGNIFICANCE:g} standard errors of {p.default:g}): the field does not "
                f"tell it from its special case; consider estimate=() "
            )
    return [o.rstrip() for o in out]


# -- the model check ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Restricted:
    """The fitted model at its solution, on the samples the score test runs on."""

    samples: Samples
    residuals: F64
    jacobian: F64
    curvature_weight: F64
    influence: F64
    data_cost: float

    @functools.cached_property
    def weighted(self) -> F64:
        """``diag(ψ') J``, shape (2N, P): shared by every model's score test."""
        out: F64 = self.jacobian * self.curvature_weight[:, None]
        return out

    @functools.cached_property
    def information(self) -> F64:
        """``Jᵀ diag(ψ') J`` of the fitted parameters, shape (P, P)."""
        out: F64 = self.jacobian.T @ self.weighted
        return out

    @functools.cached_property
    def score(self) -> F64:
        """``Jᵀ ψ``, shape (P,)."""
        out: F64 = self.jacobian.T @ self.influence
        return out


def _restricted(setup: Setup, fitted: Fitted) -> _Restricted | None:
    """The fit's residuals and Jacobian on a thinning of its samples (``SCORE_PIXELS``).

    The coarse grid when there is one, thinned further to at most ``SCORE_PIXELS``
    pixels when it has more than twice as many (and is a grid).
    """
    point = fitted.point
    if point.jacobian is None:
        return None
    samples, index = setup.samples, None
    if setup.coarse is not None and setup.coarse_index is not None:
        samples, index = setup.coarse, setup.coarse_index
    if samples.count > 2 * SCORE_PIXELS and samples.grid is not None:
        samples, thinned = thin_grid(samples, SCORE_PIXELS)
        index = thinned if index is None else index[thinned]
    if index is None:
        return _Restricted(
            samples,
            point.residuals,
            point.jacobian,
            point.curvature_weight,
            point.influence,
            point.data_cost,
        )
    n = setup.samples.count
    rows = np.concatenate([index, index + n])
    residuals = point.residuals[rows]
    cost, d1, curvature = loss_weights(residuals, setup.fit.loss, setup.fit.scale)
    return _Restricted(samples, residuals, point.jacobian[rows], curvature, d1 * residuals, cost)


@dataclasses.dataclass(frozen=True)
class _Score:
    """The score of the extra parameters at the restricted fit, and what it predicts."""

    reduction: float  # predicted relative cost reduction of one Gauss–Newton step
    step: F64  # that step for the extra parameters (from their defaults)


def _extended(problem: Problem, cls: type[IntrinsicCamera]) -> tuple[Problem, tuple[int, ...]]:
    """The problem of ``cls`` that holds the fitted one, and the indices of its extra parameters.

    ``cls``'s own parameters are its estimated ones plus those the fitted model estimates
    (by name); the others are held at the fitted problem's values where it has them, else
    at their defaults (where ``cls`` is its special case). The extra parameters are the own
    ones the fitted model does not estimate (their indices in the extended ``θ``).
    """
    own = tuple(p.name for p in cls.parameters if p.estimated or p.name in problem.own)
    fixed = {
        p.name: problem.fixed.get(p.name, p.default) for p in cls.parameters if p.name not in own
    }
    extended = dataclasses.replace(problem, model=cls, own=own, fixed=fixed)
    extra = tuple(extended.own_start + k for k, name in enumerate(own) if name not in problem.own)
    return extended, extra


def _embed(problem: Problem, extended: Problem, theta: F64) -> F64:
    """The fitted ``θ`` in the extended problem (extra parameters at their defaults)."""
    values = dict(zip(problem.own, theta[problem.own_start :], strict=True))
    own = [values.get(n, extended.parameter(n).default) for n in extended.own]
    return np.concatenate([theta[: problem.own_start], own])


def _extra_columns(fit: ImageFit, theta: F64, base: F64, extra: tuple[int, ...]) -> F64:
    """Jacobian columns ``(2N, E)`` of the extended model's extra parameters at ``θ``.

    Forward differences (step 1e-6, into the domain at a bound): one evaluation each,
    accurate to ~1e-6 relative, plenty for a test statistic.
    """
    problem = fit.problem
    _low, high = problem.bounds()
    out = np.empty((base.shape[0], len(extra)))
    for e, k in enumerate(extra):
        h = 1e-6 * max(1.0, abs(float(theta[k])))
        if theta[k] + h > high[k]:
            h = -h
        shifted = theta.copy()
        shifted[k] += h
        out[:, e] = (fit.plugin.residuals(problem, fit.samples, shifted)[0] - base) / h
    return out


def _score_test(
    fit: _Restricted,
    extended: ImageFit,
    theta: F64,
    extra: tuple[int, ...],
    *,
    declared: bool = False,
) -> _Score | None:
    """Score test of ``extended``'s ``extra`` parameters at ``θ`` (at their defaults).

    The information of the extra parameters may be singular (a parameter whose effect
    vanishes at the special case, as FOV's even ``ω`` or EUCM's ``β`` at ``α = 0``): the
    step is the minimum-norm one (pseudo-inverse), and a parameter without effect predicts
    no reduction. ``declared``: every parameter of ``extended`` beyond the fitted problem's
    is at its default, where the model is the fitted one by its declared special case, so
    the fit's residuals are its residuals at ``θ`` (to rounding: 4e-16 rad for the
    pinhole's six); otherwise they are evaluated and compared.
    """
    problem = extended.problem
    with np.errstate(all="ignore"):
        if declared:
            base = fit.residuals
        else:
            base = extended.plugin.residuals(problem, extended.samples, theta)[0]
            if not np.allclose(base, fit.residuals, rtol=1e-6, atol=1e-9):
                return None  # not this model's special case at these values
        columns = _extra_columns(extended, theta, base, extra)
    if not np.isfinite(columns).all():
        return None
    cw, psi = fit.curvature_weight, fit.influence
    a_et = columns.T @ fit.weighted
    a_ee = columns.T @ (columns * cw[:, None])
    try:
        k = np.linalg.solve(fit.information, a_et.T).T  # A_eθ A_θθ⁻¹
    except np.linalg.LinAlgError:
        return None
    # the score of the extra parameters with the fitted ones partialled out
    s_star = columns.T @ psi - k @ fit.score
    info = a_ee - k @ a_et.T
    step = -np.linalg.pinv(info, rcond=1e-10, hermitian=True) @ s_star
    reduction = 0.5 * float(s_star @ -step) / fit.data_cost if fit.data_cost > 0 else 0.0
    return _Score(reduction, step)


@dataclasses.dataclass(frozen=True)
class _Candidate:
    """A model the score test flagged, and its confirming fit (once run)."""

    name: str
    test: ImageFit
    theta: F64  # the fitted θ embedded in the extended problem
    extra: tuple[int, ...]
    score: _Score


def _confirm(setup: Setup, fitted: Fitted, candidate: _Candidate) -> tuple[float, F64] | None:
    """Fit the candidate model on the full grid: its cost and ``θ`` (None if it failed)."""
    from .prepare import ROUNDING_FIT, TOLERANCE

    test, theta = candidate.test, candidate.theta
    problem = test.problem
    low, high = problem.bounds()
    one_step = theta.copy()
    one_step[list(candidate.extra)] += candidate.score.step
    # the start: the best of the one-step estimate, the fit, and the model's own candidates
    starts = [np.clip(one_step, low, high), theta]
    with np.errstate(all="ignore"):
        starts += test.plugin.candidates(problem, test.samples, setup.fit.loss, setup.fit.scale)
    costs = [test.evaluate(np.clip(t, low, high), False).cost for t in starts]
    best = np.clip(starts[int(np.argmin(costs))], low, high)
    full = dataclasses.replace(test, samples=setup.samples)
    budget = min(setup.budget.remaining, _CONFIRM_EVALUATIONS * problem.size)
    if budget == 0:  # max_iterations is spent: no confirmation, so no warning
        return None
    solution = setup.budget.spend(full.solve(best, budget, TOLERANCE, ROUNDING_FIT))
    cost = solution.point.cost
    if not (math.isfinite(cost) and np.isfinite(solution.theta).all()):
        return None
    try:
        problem.camera(solution.theta)
    except (ArithmeticError, PFieldsError):
        return None
    return cost, solution.theta


def model_check(setup: Setup, fitted: Fitted) -> list[str]:
    """A warning when a registered model explains the field clearly better.

    For every registered model ``M`` that lists the fitted model among its
    ``special_cases`` (the unified, Brown–Conrady, FOV, division, EUCM and double sphere
    models for the pinhole): the score of ``M``'s extra estimated parameters at the fit
    (the gradient of the cost with respect to them, the fitted parameters partialled out)
    and the cost reduction one Gauss–Newton step from there predicts. That is cheap (one
    evaluation per parameter, on at most ``SCORE_PIXELS`` of the pixels). The models whose
    predicted reduction reaches ``MODEL_CHECK_REDUCTION`` (10 %; a correct model's noise
    gives ~χ²/2 n_eff, about 1 %) are fitted (each from the best of that step and ``M``'s
    own starting points) in Occam's order — fewer extra parameters first, then
    the models with analytic plugins (cheap), then by the predicted reduction — at most
    ``_CONFIRM_MODELS`` (2) of them, as the generic plugin's fits take up to a second. Of
    those whose fit confirms a reduction of at least 10 %, the warning names the first in
    that order among those within ``_SAME_COST`` (1 %) of the lowest cost, with its
    reduction and parameters, and the other models the score test flagged.

    (A test statistic against the score's covariance would not do: that covariance comes
    from the residuals, and a wrong model's residuals are the misfit itself — smooth over
    the whole image — so it would call any misfit noise. A parameter whose effect is
    of second order at the special case — FOV's even ``ω`` — is seen through the forward
    difference, a secant.)
    """
    restricted = _restricted(setup, fitted)
    if restricted is None or not restricted.data_cost > 0:
        return []
    problem = setup.problem
    # a fit without own or held parameters (the pinhole) is every extended model at its
    # defaults: its residuals need no second evaluation
    declared = not problem.own and not problem.fixed
    flagged = []
    for name, cls in MODELS.items():
        if (
            cls is problem.model
            or not issubclass(cls, IntrinsicCamera)
            or problem.model.model not in cls.special_cases
        ):
            continue
        extended_problem, extra = _extended(problem, cls)
        if not extra:
            continue
        test = ImageFit(
            extended_problem,
            calibration_for(cls),
            restricted.samples,
            setup.fit.loss,
            setup.fit.scale,
        )
        theta = _embed(problem, extended_problem, fitted.point.theta)
        score = _score_test(restricted, test, theta, extra, declared=declared)
        if score is not None and score.reduction >= MODEL_CHECK_REDUCTION:
            flagged.append(_Candidate(name, test, theta, extra, score))
    if not flagged:
        return []
    # Occam's order: fewer extra parameters first, then analytic plugins, then the
    # predicted reduction (which ranks the models poorly: the quadratic model overshoots)
    flagged.sort(key=lambda c: (len(c.extra), not c.test.plugin.analytic, -c.score.reduction))
    base = fitted.point.data_cost
    confirmed = []
    for candidate in flagged[:_CONFIRM_MODELS]:
        fit = _confirm(setup, fitted, candidate)
        if fit is not None and fit[0] <= (1 - MODEL_CHECK_REDUCTION) * base:
            confirmed.append((candidate, *fit))
    if not confirmed:
        return []
    lowest = min(cost for _, cost, _ in confirmed)
    near = [c for c in confirmed if c[1] <= (1 + _SAME_COST) * lowest]
    candidate, cost, theta = near[0]  # the first in Occam's order
    extended_problem = candidate.test.problem
    camera = extended_problem.camera(theta)
    values = ", ".join(f"{n} = {float(getattr(camera, n)):.3g}" for n in extended_problem.own)
    others = [c.name for c in flagged if c is not candidate]
    also = f"; the score test also flags {', '.join(others)}" if others else ""
    return [
        f"the field is not a {problem.model.model} camera's: a {candidate.name} fit lowers "
        f"the cost by {100 * (1 - cost / base):.0f}% ({values}); try "
        f"model={candidate.name!r} (--model {candidate.name} on the command line{also})"
    ]
