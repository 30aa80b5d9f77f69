"""What the held parameters do to an estimate: its sensitivity to them, and the widening.

A fit holds some of the model's own parameters ``h`` at assumed values ``h₀`` (the
Brown–Conrady ``k3``–``k6`` and ``s1``–``s4`` at 0 by default, ``result.held``). The
estimate's sensitivity to the held values follows from the optimality condition
``g(θ̂, h₀) = 0`` of the fitted objective (``g`` its gradient in the estimated ``θ``) by
the implicit function theorem,

    S = ∂θ̂/∂h₀ = −H⁻¹ C,    C = Jᵀ W J_h

(``H`` the fit's Gauss–Newton Hessian, priors included, ``J`` and ``J_h`` the residuals'
Jacobians in ``θ`` and in ``h`` at the optimum, ``W`` the robust loss's curvature weights
``max(ρ' + 2zρ'', 0)``; the whitened residuals and Jacobians for a GLS fit). A lens whose
value is ``h`` biases the estimate by ``S (h₀ − h)`` to first order.

What the residuals reveal. The share of the held terms' effect that ``θ`` cannot absorb,
``E = J_h + J S`` (the held columns with their projection on the estimated ones taken
out), stays in the residuals. Their best fit of the offset ``δ = h − h₀`` is
``d = −G⁻¹ J_hᵀ ψ`` (``ψ = ρ' r`` the influences, ``G = J_hᵀ W J_h + Cᵀ S`` the Schur
complement of the extended system: the held offsets' information left after ``θ``), with
the covariance ``V = G⁻¹ B̃ G⁻¹`` (``B̃`` the correlated score covariance of ``E``, the
priors' share ``Sᵀ B_p S`` included). With the prior ``δ ~ N(0, T)``, ``T = diag(τ²)``, the
posterior is ``N(m, M)``, ``M = (T⁻¹ + V⁻¹)⁻¹``, ``m = M V⁻¹ d``, with ``V⁻¹`` taken
direction by direction in the eigenbasis of ``G`` in units of ``τ`` (direction ``u``,
eigenvalue ``λ``: the information ``λ² / uᵀ B̃ u``, exact for independent residuals,
where ``B̃ = σ² G``, and stable where the columns of absorbed terms are nearly collinear),
so a held term the residuals show nothing of keeps its prior. The estimate ``θ̂`` (of
``h₀``) then errs by ``−S δ`` plus noise, whose posterior
mean square is ``S (M + m mᵀ) Sᵀ``; the noise part is the sandwich ``Σ'`` of the
influences with the held columns' best fit taken out, ``ψ' = ψ + W E d`` (its correlation
estimated with ``P + K`` fitted directions), for the misfit that ``d`` explains is not
noise: left in, the sandwich would count it as correlated noise on top of the bias term
(the double count of session 31's ``Σ + S T Sᵀ``). So [`calibrate`][pfields.calibrate]
with ``held_spread="typical"`` (the default) reports

    covariance = Σ' + S (M + m mᵀ) Sᵀ

``held_covariance = covariance − Σ`` (``Σ`` the plain sandwich, ``held_spread=None``)
and ``held_offset = m``. Over a population of lenses with ``δ ~ N(0, T)`` its mean is
``Σ + S T Sᵀ`` (``E[M + m mᵀ] = T``); a lens whose held terms are right (``δ = 0``) gets
``≈ Σ + S (M + M V⁻¹ M) Sᵀ``, small where the residuals determine the held terms; a term
the estimated ones absorb (``E ≈ 0``: Brown–Conrady's ``k3`` against ``k1, k2``) keeps
``S T Sᵀ``. ``θ̂ + S m`` and ``Σ' + S M Sᵀ`` are, to first order, the estimate and the
covariance of the fit that estimates the held terms too under the priors ``N(h₀, τ²)``
(``tests/calibration/test_held.py`` checks both). ``calibrate_many`` widens by the prior's
``S T Sᵀ`` (``widening_of``): its joint fit does not use what the residuals reveal.

``τ_h`` of ``"typical"``: the parameter's declared prior (``Parameter.prior``, the spread of
real lenses about the default) when it has one, else the root mean square offset from
``h₀`` over its declared typical range (``Parameter.typical = (a, b)``, taken as uniform:
``τ² = ((a − h₀)² + (a − h₀)(b − h₀) + (b − h₀)²) / 3``; ``(b − a)/√12`` for a range
centred on ``h₀``, 0 for a parameter declaring none).

``J_h`` comes from the fit's own Jacobian machinery: the plugin's residuals of the problem
with the held parameters estimated too, at ``(θ̂, h₀)`` (closed-form columns for a
distortion model's coefficients, ``Distortion.coefficient_jacobian``; implicit
differentiation of the unprojection for the others).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Literal

import numpy as np

from ..errors import InvalidInputError, InvalidTypeError
from .fit import ImageFit, Uncertainty
from .priors import prior_score_of, prior_values
from .problem import F64, Problem
from .solver import loss_weights
from .uncertainty import correlated_score, sandwich

__all__ = [
    "HeldSpread",
    "HeldWidening",
    "check_held_spread",
    "held_columns",
    "held_cross",
    "held_widening",
    "typical_spread",
    "widening_of",
]

#: ``held_spread`` of ``calibrate``: ``"typical"``, explicit spreads by name, or None.
HeldSpread = Literal["typical"] | Mapping[str, float] | None


@dataclasses.dataclass(frozen=True)
class HeldWidening:
    """The held parameters' share of an estimate's covariance.

    Attributes
    ----------
    spread : dict of str to float
        ``τ_h`` of each held parameter that widens (``> 0``), in its unit, in declared
        order.
    sensitivity : ndarray, shape (P, K)
        ``S = ∂θ̂/∂h₀``: the estimated parameters' (rows, in the order of
        ``Problem.names`` and their units) first-order change per unit of each held value
        (columns, in the order of ``spread``).
    covariance : ndarray, shape (P, P)
        ``S diag(τ²) Sᵀ`` (zeros when nothing widens).
    """

    spread: dict[str, float]
    sensitivity: F64
    covariance: F64
    offset: dict[str, float] = dataclasses.field(default_factory=dict)

    @classmethod
    def none(cls, size: int) -> HeldWidening:
        """No widening of a ``size``-parameter estimate."""
        return cls({}, np.zeros((size, 0)), np.zeros((size, size)))


def typical_spread(problem: Problem, name: str) -> float:
    """``τ`` of a held parameter under ``held_spread="typical"`` (module docstring)."""
    p = problem.parameter(name)
    if p.prior is not None:
        return float(p.prior)
    h0 = float(problem.fixed[name])
    a, b = (float(v) - h0 for v in p.typical)
    return math.sqrt(max(0.0, (a * a + a * b + b * b) / 3.0))


def check_held_spread(held_spread: object, problem: Problem) -> dict[str, float]:
    """Validate ``held_spread`` and give ``τ`` of every held parameter that widens.

    Returns the held parameters (in declared order) with ``τ > 0``: under ``"typical"``
    each one's ``typical_spread``; under a mapping those it names (a name of an estimated
    parameter is ignored: its uncertainty is in the covariance already); none for None.

    Raises
    ------
    InvalidTypeError
        ``held_spread`` is neither ``"typical"``, None nor a mapping of names to numbers.
    InvalidInputError
        A name the model does not have, or a spread not finite and ``≥ 0``.
    """
    if held_spread is None:
        return {}
    held = [p.name for p in problem.model.parameters if p.name in problem.fixed]
    if isinstance(held_spread, str):
        if held_spread != "typical":
            raise InvalidInputError(
                f'held_spread must be "typical", None or a mapping of the model\'s own '
                f"parameters to spreads; got {held_spread!r}"
            )
        spreads = {name: typical_spread(problem, name) for name in held}
        return {k: v for k, v in spreads.items() if v > 0}
    if not isinstance(held_spread, Mapping):
        raise InvalidTypeError(
            'held_spread must be "typical", None or a mapping of names to spreads; got '
            f"{type(held_spread).__name__}"
        )
    own = [p.name for p in problem.model.parameters]
    out: dict[str, float] = {}
    for name, value in held_spread.items():
        if name not in own:
            raise InvalidInputError(
                f"held_spread names {name!r}, which a {problem.model.model} camera does not "
                f"have; its own parameters are {own or 'none'}"
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidTypeError(
                f"held_spread[{name!r}] must be a number (the spread in the parameter's "
                f"unit); got {value!r}"
            )
        if not (math.isfinite(value) and value >= 0):
            raise InvalidInputError(
                f"held_spread[{name!r}] must be a finite spread >= 0; got {value!r}"
            )
    for name in held:
        tau = float(held_spread.get(name, 0.0))
        if tau > 0:
            out[name] = tau
    return out


def extended(problem: Problem, names: tuple[str, ...]) -> Problem:
    """``problem`` with the held parameters ``names`` estimated too (declared order)."""
    own = tuple(
        p.name for p in problem.model.parameters if p.name in problem.own or p.name in names
    )
    fixed = {k: v for k, v in problem.fixed.items() if k not in names}
    return dataclasses.replace(problem, own=own, fixed=fixed)


def held_widening(
    fit: ImageFit,
    theta: F64,
    uncertainty: Uncertainty,
    spread: Mapping[str, float],
    evaluated: F64 | None = None,
) -> HeldWidening:
    """What the held parameters add to the covariance of a solution, given its residuals.

    The residuals of the fit show the share of the held terms' effect that the estimated
    parameters cannot absorb; their best fit ``d`` of the held offsets (covariance ``V``) and
    the prior ``N(0, diag(τ²))`` give the posterior ``N(m, M)`` of ``h − h₀``, and the
    estimate's bias ``−S (h − h₀)`` has the posterior mean square ``S (M + m mᵀ) Sᵀ``. The
    noise part is the sandwich of the residuals with the held columns' best fit taken out,
    ``Σ'`` (else that share of the misfit would count twice: once as correlated noise, once
    as the held terms'). The returned ``covariance`` is the difference to the plain
    sandwich ``Σ`` (module docstring):

        covariance = Σ' − Σ + S (M + m mᵀ) Sᵀ

    Parameters
    ----------
    fit : ImageFit
        The fit that ended at ``theta`` (its plugin whitened for a GLS fit).
    theta : ndarray, shape (P,)
        The solution.
    uncertainty : Uncertainty
        The fit's at ``theta`` (``H``, the data's and the priors', and ``Σ``).
    spread : mapping of str to float
        ``τ`` of the held parameters that widen (``check_held_spread``).
    evaluated : ndarray, shape (P,), optional
        Where the fit last evaluated its Jacobian (``uncertainty``'s point), when
        ``theta`` is its polished solution: the held columns are taken there
        (``held_columns``).

    Returns
    -------
    HeldWidening
        None of it (zeros) when nothing widens or ``H`` is singular (the covariance is
        then infinite anyway).
    """
    problem = fit.problem
    if not spread:
        return HeldWidening.none(problem.size)
    columns = held_columns(fit, theta, tuple(spread), evaluated)
    hessian = uncertainty.hessian
    j, jh, w = columns.jacobian, columns.held, columns.curvature
    cross = (j * w[:, None]).T @ jh
    try:
        sensitivity = -np.linalg.solve(hessian, cross)
    except np.linalg.LinAlgError:
        return HeldWidening.none(problem.size)
    if not np.isfinite(sensitivity).all():
        return HeldWidening.none(problem.size)
    tau = np.array([spread[n] for n in spread])
    p = problem.size
    prior_jacobian = np.zeros((0, p))
    prior = np.zeros((p, p))
    if fit.active_priors:
        assert fit.prior_weight is not None
        _, grads = prior_values(fit.priors, problem, fit.plugin, theta)
        prior_jacobian = fit.prior_weight[:, None] * grads
        prior = prior_score_of(fit.priors, fit.prior_weight, prior_jacobian)
    # in units of τ: the held columns with what the estimate absorbs taken out, E, and
    # their information G, the Schur complement of the extended system
    # JₕᵀWJₕ − CᵀH⁻¹C — formed as EᵀWE + (∇p S)ᵀ(∇p S) (the same, priors' share
    # included): the difference of the Schur complement cancels ~150× of itself on
    # RADIAL, so its exactly absorbed direction (k4's column is in those of the focal,
    # k1, k2, k3) came out at ±1e-10 of the largest eigenvalue, astride the cut below,
    # and in or out by the sign of a rounding error; EᵀWE puts it at 1e-17
    s_tau = sensitivity * tau
    e = (jh + j @ sensitivity) * tau
    prior_held = prior_jacobian @ s_tau
    g = (e * w[:, None]).T @ e + prior_held.T @ prior_held
    g = 0.5 * (g + g.T)
    psi = columns.influence
    gh = tau * (jh.T @ psi)
    # the held offsets' information in the eigenbasis of G (directions u, λ = uᵀ G u): the
    # best fit d_u = −uᵀ g_h / λ, of variance uᵀ B̃ u / λ², so the information λ² / uᵀ B̃ u
    # (the sandwich direction by direction: no inverse of the nearly singular B̃ — the
    # absorbed terms' columns E are nearly collinear, and G B̃⁻¹ G amplified its error)
    lam, u = np.linalg.eigh(g)
    live = lam > 1e-12 * max(float(lam[-1]), 0.0)
    lam, u = lam[live], u[:, live]
    # the score of the live directions' columns E u / √λ (unit information each): the
    # direction G does not see is no fitted direction, and with it the columns' Hessian
    # was singular to rounding — the score's projection correction then hung on whether
    # a Cholesky of it passed (the capped correction) or failed (none): RADIAL's widened
    # standard errors moved by 40 % on a 1e-12 change of the columns
    root = np.sqrt(lam)
    e_u = (e @ u) / root
    d_u = -(u.T @ gh) / lam
    clean = psi + w * (e_u @ (root * d_u))  # the residuals with the held columns' best fit out
    both = np.concatenate([j, e_u], axis=1)
    score = correlated_score(fit.samples, clean, both, w)[1]
    noise, determined = sandwich(hessian, score[:p, :p] + prior)
    if not determined:
        return HeldWidening.none(p)
    s_u = (s_tau @ u) / root
    # uᵀB̃u / λ (the priors' share included): the variance of d_u in units of 1 / λ
    spread_u = np.diagonal(score[p:, p:]) + np.einsum("ki,kl,li->i", s_u, prior, s_u)
    seen = spread_u > 0
    # the posterior in units of τ, in the same basis (the directions G does not see keep
    # the prior): with the information i = λ² / uᵀB̃u of each, M = I − U diag(i/(1+i)) Uᵀ
    # and m = U (i/(1+i) · d_u) — an eigendecomposition of U diag(i) Uᵀ instead lost its
    # null space to the spread of the informations (an exact field's are 1e20–1e30: the
    # offset m came out 0.05 τ off 0)
    shrink = np.where(seen, lam / (lam + np.where(seen, spread_u, 1.0)), 0.0)  # i / (1 + i)
    posterior = np.eye(tau.size) - (u * shrink) @ u.T
    mean = u @ (shrink * d_u)
    second = posterior + np.outer(mean, mean)
    bias = s_tau @ second @ s_tau.T
    covariance = noise - uncertainty.covariance + 0.5 * (bias + bias.T)
    if not np.isfinite(covariance).all():
        return HeldWidening.none(p)
    offset = dict(zip(spread, (tau * mean).tolist(), strict=True))
    return HeldWidening(dict(spread), sensitivity, covariance, offset)


def widening_of(sensitivity: F64, spread: Mapping[str, float]) -> HeldWidening:
    """``S diag(τ²) Sᵀ`` of a sensitivity ``(P, K)`` (none when it is not finite).

    The prior's widening, without what the residuals reveal (``calibrate_many``).
    """
    if not np.isfinite(sensitivity).all():
        return HeldWidening.none(sensitivity.shape[0])
    tau = np.array([spread[n] for n in spread])
    scaled = sensitivity * tau
    covariance: F64 = scaled @ scaled.T
    return HeldWidening(dict(spread), sensitivity, 0.5 * (covariance + covariance.T))


@dataclasses.dataclass(frozen=True)
class HeldColumns:
    """The fit's Jacobian and the held parameters' columns at a solution (one evaluation).

    Attributes
    ----------
    jacobian : ndarray, shape (2N, P)
        ``J``, in the order of ``Problem.names``.
    held : ndarray, shape (2N, K)
        ``J_h``, in the order of the names asked for.
    influence : ndarray, shape (2N,)
        ``ψ = ρ' r``.
    curvature : ndarray, shape (2N,)
        ``W``: the loss's curvature weights.
    """

    jacobian: F64
    held: F64
    influence: F64
    curvature: F64


def held_columns(
    fit: ImageFit, theta: F64, names: tuple[str, ...], evaluated: F64 | None = None
) -> HeldColumns:
    """``J``, ``J_h``, ``ψ`` and ``W`` at ``theta``, from one evaluation.

    The fit's plugin (whitened for a GLS fit) evaluates the problem with ``names`` estimated
    too (module docstring). ``evaluated``: the point the fit last evaluated with its
    Jacobian, of which ``theta`` is the solver's polishing step (``solver._polish``, below
    the tolerance): the columns are taken there (its rays and the turn of the up are kept:
    no new unprojection), and the influences moved to ``theta`` by the fit's linear model,
    ``ψ + W J (θ − θ_e)`` — the model the polishing step solved, so the optimality
    condition ``Jᵀψ = 0`` that the widening rests on holds there as at ``theta``.
    """
    problem = fit.problem
    at = theta if evaluated is None else evaluated
    wide = extended(problem, names)
    values = {**problem.fixed, **dict(zip(problem.own, at[problem.own_start :], strict=True))}
    theta_wide = np.concatenate([at[: problem.own_start], [float(values[n]) for n in wide.own]])
    with np.errstate(all="ignore"):
        r, jac = fit.plugin.residuals(wide, fit.samples, theta_wide, jacobian=True)
        _, gradient, curvature = loss_weights(r, fit.loss, fit.scale)
    assert jac is not None
    index = {n: i for i, n in enumerate(wide.names)}
    j = jac[:, [index[n] for n in problem.names]]
    jh = jac[:, [index[n] for n in names]]
    influence = gradient * r
    if evaluated is not None:
        influence = influence + curvature * (j @ (theta - evaluated))
    return HeldColumns(j, jh, influence, curvature)


def held_cross(fit: ImageFit, theta: F64, names: tuple[str, ...]) -> F64:
    """``Jᵀ W J_h``, shape (P, K): the gradient's change per unit of each held value.

    ``J``, ``J_h`` and ``W`` at ``theta`` (``held_columns``).
    """
    columns = held_columns(fit, theta, names)
    out: F64 = (columns.jacobian * columns.curvature[:, None]).T @ columns.held
    return out
