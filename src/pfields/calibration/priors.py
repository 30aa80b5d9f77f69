"""Gaussian priors on camera parameters, weighted consistently with correlated residuals.

``priors={"cx": (160.0, 32.0), "vfov": (1.2, 0.2)}`` adds, for each named parameter ``k``
with value ``g_k(θ)``, the residual

    p_k = √τ_k · (g_k(θ) − mean_k) / sigma_k

to the least-squares problem (linear loss). Its weight ``τ_k`` is what makes the prior
count as much as it should against the field: the field's residuals enter the cost with
unit weight, but correlated residuals carry less information than their number says, so a
prior weighted as ``1/sigma²`` against them would count too little (and one against
independent-residual weights too much). ``τ_k`` is the variance per unit of curvature of
the field's fit in the direction of ``g_k``,

    τ_k = (∇g_k · H⁻¹ B H⁻¹ · ∇g_k) / (∇g_k · H⁻¹ · ∇g_k),

from the sandwich covariance of a first fit without the priors
([`pfields.calibration.uncertainty`][pfields.calibration.uncertainty]); it is ``σ²`` for
independent residuals of variance ``σ²`` and grows with the correlation. Then the minimum
of the cost is (to first order) the Gaussian posterior's mode, and the reported covariance
is the posterior's.

A model declares a prior for the own parameters whose values a field alone does not
separate from the others (``Parameter.prior``: the spread of real lenses about the default,
e.g. the thin-prism terms): when such a parameter is estimated, its declared prior is added
unless ``priors`` names it (then the call's wins); ``CalibrationResult.priors`` lists every
prior used, the declared ones included.

Names and units: ``roll``, ``pitch``, ``vfov`` (radians; ``vfov`` is
[`pfields.centered_vfov`][pfields.centered_vfov]), ``focal`` (or ``fx``, ``fy`` with
``separate_focals``; pixels), ``cx``, ``cy`` (pixels, when estimated) and the model's own
estimated parameters (``xi``, distortion coefficients, ... in their own units).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from ..cameras import centered_vfov
from ..errors import InvalidInputError, InvalidTypeError
from .base import ModelCalibration
from .problem import F64, Problem, normalise_angles

__all__ = [
    "MIN_WEIGHT",
    "Prior",
    "PriorTerm",
    "check_priors",
    "declared_priors",
    "prior_names",
    "prior_score",
    "prior_score_of",
    "prior_values",
    "prior_weights",
]

#: A Gaussian prior: ``(mean, sigma)`` in the parameter's unit.
Prior = tuple[float, float]

#: Smallest ``τ`` (radians²): on an exact field a prior still lifts a singular direction.
MIN_WEIGHT = 1e-24


@dataclasses.dataclass(frozen=True)
class PriorTerm:
    """One Gaussian prior: the parameter's name, mean and standard deviation."""

    name: str
    mean: float
    sigma: float


def prior_names(problem: Problem) -> tuple[str, ...]:
    """The names a prior may take for this problem, in a fixed order."""
    names = ["roll", "pitch", "vfov"]
    names += ["fx", "fy"] if problem.separate_focals else ["focal"]
    names += [n for n in ("cx", "cy") if n in problem.names]
    names += list(problem.own)
    return tuple(names)


def declared_priors(problem: Problem) -> tuple[PriorTerm, ...]:
    """The priors the model declares for its estimated own parameters (``Parameter.prior``)."""
    out = []
    for name in problem.own:
        p = problem.parameter(name)
        if p.prior is not None:
            out.append(PriorTerm(name, p.default, p.prior))
    return tuple(out)


def check_priors(priors: Mapping[str, Prior] | None, problem: Problem) -> tuple[PriorTerm, ...]:
    """Validate ``priors`` and add the model's declared ones it does not name.

    ``priors``: known names of estimated parameters, finite means, sigmas > 0. The model's
    declared priors (``declared_priors``) of the parameters ``priors`` does not name are
    added; the terms come in the order of ``prior_names``.

    Raises
    ------
    InvalidTypeError
        ``priors`` is not a mapping, or a value is not a ``(mean, sigma)`` pair.
    InvalidInputError
        An unknown name or one that is not estimated, a non-finite mean, a sigma ``≤ 0``.
    """
    declared = declared_priors(problem)
    if priors is None:
        return declared
    if not isinstance(priors, Mapping):
        raise InvalidTypeError(
            f"priors must be a mapping of names to (mean, sigma); got {type(priors).__name__}"
        )
    allowed = prior_names(problem)
    terms = []
    for name, value in priors.items():
        if name not in allowed:
            raise InvalidInputError(
                f"priors names {name!r}, which this fit does not estimate; priors may name "
                f"{', '.join(allowed)}"
            )
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
            raise InvalidTypeError(
                f"priors[{name!r}] must be a (mean, sigma) pair in the parameter's unit; "
                f"got {value!r}"
            )
        try:
            mean, sigma = float(value[0]), float(value[1])
        except (TypeError, ValueError) as error:
            raise InvalidTypeError(
                f"priors[{name!r}] must be a pair of numbers; got {value!r}"
            ) from error
        if not math.isfinite(mean):
            raise InvalidInputError(f"priors[{name!r}] mean must be finite; got {mean!r}")
        if not (math.isfinite(sigma) and sigma > 0):
            raise InvalidInputError(f"priors[{name!r}] sigma must be finite and > 0; got {sigma!r}")
        terms.append(PriorTerm(name, mean, sigma))
    terms += [t for t in declared if t.name not in priors]
    order = {n: i for i, n in enumerate(allowed)}
    return tuple(sorted(terms, key=lambda t: order[t.name]))


def prior_values(
    terms: tuple[PriorTerm, ...], problem: Problem, plugin: ModelCalibration, theta: F64
) -> tuple[F64, F64]:
    """``g_k(θ) − mean_k`` (angles wrapped) and the gradients ``∇g_k``, shapes (K,), (K, P)."""
    values = np.zeros(len(terms))
    grads = np.zeros((len(terms), problem.size))
    index = {n: i for i, n in enumerate(problem.names)}
    roll, pitch = normalise_angles(float(theta[0]), float(theta[1]))
    flipped = abs(math.remainder(float(theta[1]), 2 * math.pi)) > math.pi / 2
    for k, term in enumerate(terms):
        name = term.name
        if name == "roll":
            values[k] = math.remainder(roll - term.mean, 2 * math.pi)
            grads[k, 0] = 1.0
        elif name == "pitch":
            values[k] = pitch - term.mean
            grads[k, 1] = -1.0 if flipped else 1.0
        elif name == "vfov":
            values[k] = centered_vfov(problem.camera(theta)) - term.mean
            grads[k] = plugin.vfov_gradient(problem, theta)
        elif name in ("focal", "fx", "fy"):
            i = index["log_fy" if name == "fy" else "log_fx" if name == "fx" else "log_focal"]
            focal = math.exp(float(theta[i]))
            values[k] = focal - term.mean
            grads[k, i] = focal
        else:  # cx, cy, own parameters: the parameter itself
            i = index[name]
            values[k] = float(theta[i]) - term.mean
            grads[k, i] = 1.0
    return values, grads


def prior_weights(
    terms: tuple[PriorTerm, ...],
    grads: F64,
    inverse_hessian: F64,
    covariance: F64,
    fallback: float,
) -> F64:
    """``√τ_k / sigma_k`` for each prior (the factor of its residual), shape (K,).

    ``τ_k = ∇g_k·Cov·∇g_k / ∇g_k·H⁻¹·∇g_k`` from a fit without the priors; where that fit
    does not determine ``g_k`` (a singular ``H``), ``fallback`` (the caller's average
    variance per curvature, ``tr B / tr H``).
    """
    out = np.zeros(len(terms))
    finite = bool(np.isfinite(covariance).all() and np.isfinite(inverse_hessian).all())
    taus = np.full(len(terms), math.nan)
    if finite:
        for k in range(len(terms)):
            g = grads[k]
            curvature = float(g @ inverse_hessian @ g)
            variance = float(g @ covariance @ g)
            if curvature > 0 and variance >= 0:
                taus[k] = variance / curvature
    taus = np.where(np.isfinite(taus), taus, fallback)
    taus = np.maximum(taus, MIN_WEIGHT)
    for k, term in enumerate(terms):
        out[k] = math.sqrt(taus[k]) / term.sigma
    return out


def prior_score(
    terms: tuple[PriorTerm, ...],
    weight: F64,
    problem: Problem,
    plugin: ModelCalibration,
    theta: F64,
) -> F64:
    """The priors' share of the score covariance ``B`` at ``θ``, shape (P, P).

    ``Σ_k τ_k ∇p_kᵀ ∇p_k`` with ``∇p_k = w_k ∇g_k`` and ``τ_k = (w_k sigma_k)²`` (``w_k``
    the prior residuals' weights ``√τ_k / sigma_k``): each prior's residual has the variance
    of one unit of the field's curvature in its direction (module docstring).
    """
    _, grads = prior_values(terms, problem, plugin, theta)
    return prior_score_of(terms, weight, weight[:, None] * grads)


def prior_score_of(terms: tuple[PriorTerm, ...], weight: F64, prior_jacobian: F64) -> F64:
    """``prior_score`` from the weighted prior residuals' Jacobian ``∇p`` (K, P)."""
    tau = (weight * np.array([t.sigma for t in terms])) ** 2
    out: F64 = prior_jacobian.T @ (prior_jacobian * tau[:, None])
    return out
