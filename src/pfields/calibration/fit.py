"""Fitting one image: the problem evaluated at ``θ``, the solve, the honest covariance.

``ImageFit`` binds a problem (what is estimated), its
plugin (how residuals are computed), the samples, the loss and the priors;
``ImageFit.evaluate`` gives the solver's point
(cost, normal system) and ``ImageFit.uncertainty``
the sandwich covariance at the solution. ``calibrate`` drives one image through it;
``calibrate_many`` evaluates many and couples them.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from .base import ModelCalibration
from .priors import PriorTerm, prior_score_of, prior_values, prior_weights
from .problem import F64, Problem, Samples
from .solver import DAMPING_FALL, DenseSystem, Solution, levenberg_marquardt, robust_normal
from .uncertainty import ResidualCorrelation, correlated_score, sandwich

__all__ = ["LARGE_RESIDUAL", "ImageFit", "ImagePoint", "Uncertainty", "residual_warning"]

#: A fit whose median angle error (radians, up and latitude residuals together) is above
#: this explains the field poorly: ``residual_warning`` says so (pure noise, a wrong
#: model, a broken field), whatever the solver's convergence.
LARGE_RESIDUAL = math.radians(10.0)


@dataclasses.dataclass(frozen=True)
class ImagePoint:
    """One image's problem at ``θ`` (a [`Point`][pfields.calibration.solver.Point]).

    Attributes
    ----------
    theta : ndarray, shape (P,)
    cost : float
        Robust cost of the residuals plus ``½ Σ p_k²`` of the priors.
    data_cost : float
        The robust cost of the residuals alone.
    residuals : ndarray, shape (2N,)
    jacobian : ndarray, shape (2N, P), or None
    gradient_weight, curvature_weight : ndarray, shape (2N,)
        ``ρ'`` and ``max(ρ' + 2zρ'', 0)`` of the loss.
    prior_residuals : ndarray, shape (K,)
    prior_jacobian : ndarray, shape (K, P), or None
    data_normal : (ndarray (P, P), ndarray (P,)), or None
        ``Jᵀ diag(ψ') J`` and ``Jᵀ ψ`` when computed with the weights (else from
        ``jacobian`` on demand).
    """

    theta: F64
    cost: float
    data_cost: float
    residuals: F64
    jacobian: F64 | None
    gradient_weight: F64
    curvature_weight: F64
    prior_residuals: F64
    prior_jacobian: F64 | None
    data_normal: tuple[F64, F64] | None = None

    @functools.cached_property
    def data_hessian(self) -> F64:
        """``Jᵀ diag(ψ') J``, shape (P, P)."""
        if self.data_normal is not None:
            return self.data_normal[0]
        assert self.jacobian is not None
        jw = self.jacobian * np.sqrt(self.curvature_weight)[:, None]
        out: F64 = jw.T @ jw  # numpy's matmul takes the symmetric (syrk) route
        return out

    @property
    def influence(self) -> F64:
        """``ψ = ρ' r``: each residual's pull on the estimate, shape (2N,)."""
        out: F64 = self.gradient_weight * self.residuals
        return out

    @functools.cached_property
    def normal(self) -> DenseSystem | None:
        """The dense normal system (None without the Jacobian)."""
        if self.jacobian is None:
            return None
        hessian = self.data_hessian.copy()
        if self.data_normal is not None:
            grad = self.data_normal[1].copy()
        else:
            grad = self.jacobian.T @ self.influence
        if self.prior_jacobian is not None and self.prior_jacobian.size:
            hessian += self.prior_jacobian.T @ self.prior_jacobian
            grad = grad + self.prior_jacobian.T @ self.prior_residuals
        return DenseSystem(hessian, grad)

    def system(self) -> DenseSystem | None:
        """The solver's normal system."""
        return self.normal


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """The sandwich covariance at a solution and what it is made of.

    Attributes
    ----------
    covariance : ndarray, shape (P, P)
        ``H⁻¹ B H⁻¹`` (``inf`` when ``H`` is singular).
    determined : bool
        ``H`` is not singular.
    hessian : ndarray, shape (P, P)
        ``H``: the data's robust Gauss–Newton Hessian plus the priors'.
    score : ndarray, shape (P, P)
        ``B``: the covariance of the gradient (data with correlated residuals, priors).
    correlation : ResidualCorrelation
        The residuals' estimated spatial covariance.
    """

    covariance: F64
    determined: bool
    hessian: F64
    score: F64
    correlation: ResidualCorrelation


@dataclasses.dataclass(frozen=True)
class ImageFit:
    """The least-squares problem of one image.

    Attributes
    ----------
    problem : Problem
    plugin : ModelCalibration
    samples : Samples
    loss : str
    scale : float
        The loss scale ``C`` (radians).
    priors : tuple of PriorTerm
    prior_weight : ndarray, shape (K,), or None
        ``√τ_k / sigma_k`` (``prior_weights``); None until known (priors then inactive).
    """

    problem: Problem
    plugin: ModelCalibration
    samples: Samples
    loss: str
    scale: float
    priors: tuple[PriorTerm, ...] = ()
    prior_weight: F64 | None = None

    @property
    def active_priors(self) -> bool:
        """Priors are given and weighted."""
        return bool(self.priors) and self.prior_weight is not None

    def evaluate(self, theta: F64, jacobian: bool, *, trial: bool = False) -> ImagePoint:
        """The problem at ``θ`` (with the Jacobian on request).

        ``trial`` (without the Jacobian): a solver's trial step, whose residuals may be
        bounds of the exact ones (``ModelCalibration.trial_residuals``).
        """
        try:
            with np.errstate(all="ignore"):
                if trial and not jacobian:
                    r = self.plugin.trial_residuals(self.problem, self.samples, theta)
                    jac = None
                else:
                    r, jac = self.plugin.residuals(
                        self.problem, self.samples, theta, jacobian=jacobian
                    )
                cost, d1, curvature, normal = robust_normal(r, jac, self.loss, self.scale)
        except (ArithmeticError, ValueError):  # a trial so far out that the camera overflows
            size = 2 * self.samples.count
            nothing = np.full(size, np.nan)
            return ImagePoint(
                theta, math.inf, math.inf, nothing, None, nothing, nothing, np.zeros(0), None
            )
        point = ImagePoint(
            theta=theta,
            cost=cost,
            data_cost=cost,
            residuals=r,
            jacobian=jac,
            gradient_weight=d1,
            curvature_weight=curvature,
            prior_residuals=np.zeros(0),
            prior_jacobian=np.zeros((0, self.problem.size)) if jacobian else None,
            data_normal=normal,
        )
        return self.with_prior_terms(point)

    def with_prior_terms(self, point: ImagePoint) -> ImagePoint:
        """``point`` (data terms evaluated) with this fit's prior terms and cost.

        The data terms do not depend on the priors' weights: a point of the fit without
        them becomes one of the fit with them at no evaluation (``solve``'s ``start``).
        """
        theta, cost = point.theta, point.data_cost
        if self.active_priors:
            assert self.prior_weight is not None
            values, grads = prior_values(self.priors, self.problem, self.plugin, theta)
            p = self.prior_weight * values
            pj = self.prior_weight[:, None] * grads
            cost += 0.5 * float(p @ p)
        else:
            p, pj = np.zeros(0), np.zeros((0, self.problem.size))
        if not np.isfinite(point.residuals).all():
            cost = np.inf
        return dataclasses.replace(
            point,
            cost=cost,
            prior_residuals=p,
            prior_jacobian=pj if point.jacobian is not None else None,
        )

    def solve(
        self,
        theta0: F64,
        max_nfev: int,
        tolerance: float,
        exact_rms: float = 0.0,
        start: ImagePoint | None = None,
        damping_fall: float = DAMPING_FALL,
    ) -> Solution:
        """Levenberg–Marquardt from ``θ0`` inside the problem's bounds.

        It stops as converged when the residuals' RMS per pixel is at most ``exact_rms``
        radians (an exact fit; the cost is then ``≤ exact_rms² · N``). ``start``: the data
        terms at ``θ0`` with their Jacobian, if known (of this fit's samples and loss; its
        priors' terms are recomputed), which saves the first evaluation. ``damping_fall``:
        the most the damping falls per accepted step (``solver.levenberg_marquardt``).
        """
        low, high = self.problem.bounds()
        known = None
        if start is not None and start.jacobian is not None:
            known = self.with_prior_terms(start)
            theta0 = start.theta
        return levenberg_marquardt(
            self.trial_evaluate,
            theta0,
            low,
            high,
            max_nfev=max_nfev,
            tolerance=tolerance,
            jacobian_with_residuals=self.plugin.analytic,
            start=known,
            exact_cost=exact_rms**2 * self.samples.count,
            damping_fall=damping_fall,
        )

    def trial_evaluate(self, theta: F64, jacobian: bool) -> ImagePoint:
        """The solver's evaluation: without the Jacobian, a trial step's (``evaluate``)."""
        return self.evaluate(theta, jacobian, trial=not jacobian)

    def with_priors(self, point: ImagePoint, uncertainty: Uncertainty) -> ImageFit:
        """The fit with its priors weighted from a first fit's uncertainty (``τ_k``)."""
        if not self.priors:
            return self
        _, grads = prior_values(self.priors, self.problem, self.plugin, point.theta)
        h, b = uncertainty.hessian, uncertainty.score
        trace = float(np.trace(h))
        fallback = float(np.trace(b)) / trace if trace > 0 else 0.0
        if uncertainty.determined:
            values, vectors = np.linalg.eigh(h)
            inverse = (vectors / values) @ vectors.T
        else:
            inverse = np.full_like(h, np.inf)
        weights = prior_weights(self.priors, grads, inverse, uncertainty.covariance, fallback)
        return dataclasses.replace(self, prior_weight=weights)

    def uncertainty(self, point: ImagePoint) -> Uncertainty:
        """The sandwich covariance at ``point`` (evaluated with its Jacobian)."""
        assert point.jacobian is not None
        data_hessian = point.data_hessian  # the solver's: not formed again for the correction
        correlation, score = correlated_score(
            self.samples, point.influence, point.jacobian, point.curvature_weight, data_hessian
        )
        hessian = data_hessian.copy()
        if self.active_priors and point.prior_jacobian is not None:
            assert self.prior_weight is not None
            pj = point.prior_jacobian
            hessian += pj.T @ pj
            score = score + prior_score_of(self.priors, self.prior_weight, pj)
        covariance, determined = sandwich(hessian, score)
        return Uncertainty(covariance, determined, hessian, score, correlation)


def residual_warning(samples: Samples, residuals: F64) -> str | None:
    """A warning when the fitted residuals are large (median above ``LARGE_RESIDUAL``).

    The residuals are taken as plain angle errors (their weights divided out); the median
    is robust to the outliers the loss discounts. None when the fit explains the field.
    """
    n = samples.count
    up, latitude = np.abs(residuals[:n]), np.abs(residuals[n:])
    # the median is above the limit iff more than half of the errors are, unless exactly
    # half are (then the mean of the middle two decides): counted without the division
    # and the sort; the median itself only for the message
    used = int(np.count_nonzero(samples.sqrt_up > 0)) + int(
        np.count_nonzero(samples.sqrt_latitude > 0)
    )
    if used == 0:
        return None
    above = int(np.count_nonzero(up > LARGE_RESIDUAL * samples.sqrt_up)) + int(
        np.count_nonzero(latitude > LARGE_RESIDUAL * samples.sqrt_latitude)
    )
    if 2 * above < used:
        return None
    weights = np.concatenate([samples.sqrt_up, samples.sqrt_latitude])
    positive = weights > 0
    with np.errstate(all="ignore"):
        errors = np.abs(residuals[positive] / weights[positive])
    median = float(np.median(errors))
    if not median > LARGE_RESIDUAL:
        return None
    return (
        f"the residuals are large (median angle error {math.degrees(median):.1f}°, above "
        f"{math.degrees(LARGE_RESIDUAL):.0f}°): the fitted camera does not explain the field "
        "(noise, a wrong model or a broken field), converged or not"
    )
