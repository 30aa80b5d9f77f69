"""Levenberg–Marquardt on the normal equations, with robust losses, priors and bounds.

[`calibrate`][pfields.calibrate] and [`calibrate_many`][pfields.calibrate_many] minimise

    cost(θ) = ½ C² Σ_i ρ((r_i(θ)/C)²) + ½ Σ_k p_k(θ)²

(``r`` the residuals of the field, ``ρ`` a robust loss of scale ``C``, ``p`` the residuals of
Gaussian priors). Each iteration solves the small ``P × P`` system

    (H + μ diag H) δ = −g,    g = Jᵀ (ρ' r) + J_pᵀ p,    H = Jᵀ diag(ρ' + 2 z ρ'') J + J_pᵀ J_p

(``z = (r/C)²``; the curvature weights are clipped at 0, as scipy's robust scaling does), so
the cost of an iteration is one pass over the residuals and their Jacobian — no SVD of the
``2N × P`` Jacobian (what made scipy's ``least_squares`` slow with every pixel). The damping
``μ`` follows Nielsen's rule (its fall per accepted step floored at ``damping_fall``, 1/3;
the start grid's race takes 1/100: a curved valley of nearly degenerate parameters, e.g. the
numerator and denominator terms of a rational distortion, is crawled along while ``μ`` falls
to the Gauss–Newton step), except that a step accepted right after a rejected one does not
lower ``μ``: the rejection showed the model failing at a step about twice as long, and falling
at once re-proposes it (at a wall, below, two rejected trials for each accepted step, where
keeping ``μ`` takes about one); bounds (the models' own parameters, e.g. ``ξ ≥ 0``) are kept by
clipping the step and freezing the parameters at a bound that the gradient pushes outward.
Termination mirrors scipy's: relative cost change below ``ftol`` (measured, or predicted
by the Newton decrement ``½ gᵀ H⁻¹ g`` before a step is tried), step below
``xtol · (xtol + ‖θ‖)``, or scaled gradient below ``gtol``; the converged ``θ`` then takes
the last Newton step of its quadratic model (no evaluation: it is below the tolerance).

A lens model's cost has walls: at a fold of the distortion a pixel turns invisible and its
residual jumps to the largest there is, while just inside the fold its ray, and so its
residual, moves ever faster — the cost falls steeply up to the wall, and a fit can end
there. Two rules keep such a solve honest and bounded. A step is taken only where the
*exact* cost falls: a trial's cost (``evaluate(θ, False)``) may be a cheaper route's that
does not see the wall (a warm unprojection converging where the model's own calls the
pixel unseen), so a trial that looks lower is evaluated exactly, with its Jacobian, before
it is taken. And a rejected step below ``ftol`` in the metric of the curvature
(``½ δᵀ H δ < ftol · cost``, the Newton decrement's test applied to the step the damping
proposed) ends the solve as converged (status 3): a smooth cost does not reject a step
that short, so the solve is at a wall (or at rounding), within the tolerance of it in the
units of ``θ``'s own uncertainty. (The Euclidean step test needed the steps to shrink to
``1e-10 ‖θ‖`` there: 40–110 evaluations of a fit's budget on one wall.)

[`NormalSystem`][pfields.calibration.solver.NormalSystem] is the dense system of one image;
``calibrate_many`` supplies a block-arrow system solved through its Schur complement.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .._compiled import Kernels
from .problem import F64

__all__ = [
    "KERNELS",
    "MIN_SAMPLES",
    "DenseSystem",
    "NormalSystem",
    "Point",
    "Solution",
    "levenberg_marquardt",
    "loss_weights",
    "robust_normal",
    "robust_rho",
]

#: The largest step (relative to ``max(1, |θ_i|)``) the final Newton step may take.
POLISH_STEP = 1e-3
#: Smallest relative diagonal of ``H`` used for the damping (keeps singular systems solvable).
_TINY = 1e-30
#: The most ``μ`` falls after one accepted step (Nielsen's rule).
DAMPING_FALL = 1.0 / 3.0
#: ``μ`` of the first step, relative to the diagonal of ``H``.
INITIAL_DAMPING = 1e-3
#: Residuals per block of ``robust_normal``: the per-residual temporaries of the loss stay
#: in the core's cache (whole-length ones of 10⁵ pixels went to memory, and their fresh
#: pages cost more than the arithmetic), and ``Jᵀ W J`` of a block is one small product.
_BLOCK = 8192
#: The calibration's compiled kernels (``pfields[fast]``): the pinhole's residuals and
#: Jacobian (``pinhole.pinhole_residuals``), the loss's weights and normal equations
#: (``robust_normal``).
KERNELS = Kernels("pfields.calibration._compiled_kernels")
#: Sampled pixels from which a problem takes the compiled kernels (``2 × MIN_SAMPLES``
#: residuals for ``robust_normal``): every-pixel fits of ~180² pixels and more, never the
#: default grid of 4 096 (the first kernel call of a process imports numba and loads the
#: kernels, ~0.5–1 s, repaid by some 20 every-pixel fits of 320²). The choice depends on
#: the call alone, so the same call gives the same bits in every process.
MIN_SAMPLES = 1 << 15
#: Residuals per chunk of ``robust_rows`` (a multiple of its blocks of 2 048): each
#: chunk's sums in a slot of their own, added in order after the two threads have run,
#: so the bits do not depend on the threads.
_CHUNK = 1 << 14
#: ``robust_rows``' codes of the losses.
_LOSS_CODES = {"linear": 0, "huber": 1, "soft_l1": 2, "cauchy": 3, "arctan": 4}


def robust_rho(z: F64, loss: str) -> tuple[F64, F64, F64]:
    """``ρ(z)``, ``ρ'(z)``, ``ρ''(z)`` of scipy's named losses, ``z = (r/C)²``."""
    if loss == "linear":
        one = np.ones_like(z)
        return z, one, np.zeros_like(z)
    if loss == "huber":
        s = np.sqrt(np.maximum(z, 1.0))
        rho = np.where(z > 1, 2 * s - 1, z)
        d1 = 1.0 / s
        d2 = np.where(z > 1, -0.5 / (s * s * s), 0.0)
        return rho, d1, d2
    if loss == "soft_l1":
        t = 1.0 + z
        s = np.sqrt(t)
        return 2 * (s - 1), 1.0 / s, -0.5 / (t * s)
    if loss == "cauchy":
        t = 1.0 + z
        return np.log1p(z), 1.0 / t, -1.0 / (t * t)
    # arctan
    t = 1.0 + z * z
    return np.arctan(z), 1.0 / t, -2.0 * z / (t * t)


def loss_weights(residuals: F64, loss: str, scale: float) -> tuple[float, F64, F64]:
    """Robust cost and the weights of the gradient and of the curvature.

    Returns
    -------
    cost : float
        ``½ C² Σ ρ((r/C)²)``.
    gradient_weight : ndarray, shape (M,)
        ``ρ'``: the gradient is ``Jᵀ (ρ' r)`` and ``ρ' r`` is the residual's influence.
    curvature_weight : ndarray, shape (M,)
        ``max(ρ' + 2 z ρ'', 0)``: the Gauss–Newton Hessian is ``Jᵀ diag(·) J``.
    """
    z = (residuals / scale) ** 2
    if loss == "linear":
        one = np.ones_like(z)
        return 0.5 * float(residuals @ residuals), one, one
    if loss == "huber":  # ρ' + 2zρ'' is 1 inside, 0 outside
        inside = z <= 1
        s = np.sqrt(np.maximum(z, 1.0))
        cost = 0.5 * scale * scale * float(np.sum(np.where(inside, z, 2 * s - 1)))
        return cost, 1.0 / s, inside.astype(np.float64)
    if loss == "cauchy":  # ρ' + 2zρ'' = (1 − z) / (1 + z)²
        d1 = 1.0 / (1.0 + z)
        curvature = (1.0 - z) * d1
        curvature *= d1
        np.maximum(curvature, 0.0, out=curvature)
        return 0.5 * scale * scale * float(np.sum(np.log1p(z))), d1, curvature
    rho, d1, d2 = robust_rho(z, loss)
    cost = 0.5 * scale * scale * float(np.sum(rho))
    curvature = np.maximum(d1 + 2.0 * z * d2, 0.0)
    return cost, d1, curvature


def robust_normal(
    residuals: F64, jacobian: F64 | None, loss: str, scale: float
) -> tuple[float, F64, F64, tuple[F64, F64] | None]:
    """``loss_weights`` and, with the Jacobian, the data's normal equations, in blocks.

    Parameters
    ----------
    residuals : ndarray, shape (M,)
    jacobian : ndarray, shape (M, P), or None
    loss : str
    scale : float

    Returns
    -------
    cost, gradient_weight, curvature_weight
        As ``loss_weights``.
    normal : (ndarray (P, P), ndarray (P,)) or None
        ``Jᵀ diag(ψ') J`` and ``Jᵀ (ρ' r)`` (None without the Jacobian).

    Notes
    -----
    One pass in blocks of ``_BLOCK`` residuals: the weights of a block, then its
    contributions to ``JᵀWJ`` and ``Jᵀψ`` while it is in cache. The same numbers as
    ``loss_weights`` and the whole-length products, to rounding. From ``2 × MIN_SAMPLES``
    residuals on, the compiled kernel ``robust_rows`` when numba is installed, on the
    kernels' threads in chunks of ``_CHUNK`` residuals (equal to this route to rounding:
    the sums are taken in another order — the same for any thread count — and a noisy
    block's Cauchy cost is a logarithm of products, within 3.1e-14 of the sum of
    ``log1p``).
    """
    m = residuals.shape[0]
    d1, curvature = np.empty(m), np.empty(m)
    size = 0 if jacobian is None else jacobian.shape[1]
    both = np.zeros((size, size + 1))  # [JᵀWJ | Jᵀψ]
    if m >= 2 * MIN_SAMPLES and loss in _LOSS_CODES:
        jac_t = np.zeros((0, m)) if jacobian is None else jacobian.T
        chunks = -(-m // _CHUNK)
        parts, totals = np.zeros((chunks, size, size + 1)), np.zeros(chunks)
        code = _LOSS_CODES[loss]
        arguments = (residuals, jac_t, code, scale, _CHUNK, d1, curvature, parts, totals)
        if KERNELS.run_rows("robust_rows", chunks, *arguments):
            cost = 0.5 * scale * scale * float(totals.sum())
            if jacobian is None:
                return cost, d1, curvature, None
            both = parts.sum(axis=0)
            upper = np.triu(both[:, :size])
            hessian = upper + np.triu(upper, 1).T
            return cost, d1, curvature, (hessian, both[:, size].copy())
    weighted = np.empty((size + 1, min(m, _BLOCK)))
    cost = 0.0
    for k0 in range(0, m, _BLOCK):
        k1 = min(m, k0 + _BLOCK)
        r = residuals[k0:k1]
        part, d1[k0:k1], curvature[k0:k1] = loss_weights(r, loss, scale)
        cost += part
        if jacobian is not None:
            # one product J_bᵀ [W J_b, ψ_b] for both (a single-threaded BLAS call at
            # this size: OpenBLAS's threads cost more than they save on blocks this short)
            rows = jacobian[k0:k1].T  # (P, B): contiguous rows for a (P, M) layout's view
            block = weighted[:, : k1 - k0]
            np.multiply(rows, curvature[k0:k1], out=block[:size])
            np.multiply(d1[k0:k1], r, out=block[size])
            both += rows @ block.T
    if jacobian is None:
        return cost, d1, curvature, None
    hessian = 0.5 * (both[:, :size] + both[:, :size].T)
    return cost, d1, curvature, (hessian, both[:, size].copy())


class NormalSystem(Protocol):
    """The linearised problem at one point: gradient, Hessian, and its damped solve."""

    def gradient(self) -> F64:
        """``g``, shape ``(P,)``."""
        ...

    def diagonal(self) -> F64:
        """The diagonal of ``H``, shape ``(P,)``."""
        ...

    def solve(self, mu: float, free: NDArray[np.bool_]) -> F64 | None:
        """``δ`` with ``(H + μ diag H) δ = −g`` over the free parameters (0 elsewhere)."""
        ...

    def curvature(self, step: F64) -> float:
        """``δᵀ H δ``."""
        ...


@dataclasses.dataclass(frozen=True)
class DenseSystem:
    """A dense normal system ``H δ = −g`` (one image)."""

    hessian: F64
    grad: F64

    def gradient(self) -> F64:
        """``g``."""
        return self.grad

    def diagonal(self) -> F64:
        """``diag H``."""
        out: F64 = np.diagonal(self.hessian).copy()
        return out

    def solve(self, mu: float, free: NDArray[np.bool_]) -> F64 | None:
        """The damped Gauss–Newton step over the free parameters."""
        step = np.zeros(self.grad.shape[0])
        if not free.any():
            return step
        h = self.hessian[np.ix_(free, free)]
        d = np.maximum(np.diagonal(h), _TINY * max(1.0, float(np.max(np.abs(h)))))
        try:
            step[free] = -np.linalg.solve(h + mu * np.diag(d), self.grad[free])
        except np.linalg.LinAlgError:
            return None
        return step if bool(np.isfinite(step).all()) else None

    def curvature(self, step: F64) -> float:
        """``δᵀ H δ``."""
        return float(step @ self.hessian @ step)


class Point(Protocol):
    """The problem evaluated at one ``θ``: its cost and, when asked for, its normal system."""

    @property
    def cost(self) -> float:
        """The cost at ``θ`` (``inf`` where it cannot be evaluated)."""
        ...

    def system(self) -> NormalSystem | None:
        """The linearised problem (None if the point was evaluated without the Jacobian)."""
        ...


@dataclasses.dataclass(frozen=True)
class Solution:
    """Where the solver stopped.

    Attributes
    ----------
    theta : ndarray, shape (P,)
        The parameters.
    point : Point
        The problem evaluated there, with its normal system.
    status : int
        1 gradient, 2 cost change, 3 step size below tolerance (or a rejected step below
        it in the curvature's metric: at a wall), 4 an exact fit (converged);
        0 evaluation budget exhausted; −1 no finite evaluation.
    message : str
        The status in words.
    nfev, njev : int
        Evaluations of the residuals and of the Jacobian.
    """

    theta: F64
    point: Point
    status: int
    message: str
    nfev: int
    njev: int


_MESSAGES = {
    1: "converged: the gradient is below its tolerance",
    2: "converged: the relative cost change is below its tolerance",
    3: "converged: the step is below its tolerance",
    4: "converged: the residuals are at rounding level (an exact fit)",
    0: "the evaluation budget is exhausted",
    -1: "no finite evaluation",
}


def levenberg_marquardt(
    evaluate: Callable[[F64, bool], Point],
    theta0: F64,
    low: F64,
    high: F64,
    *,
    max_nfev: int,
    tolerance: float,
    jacobian_with_residuals: bool,
    start: Point | None = None,
    exact_cost: float = 0.0,
    damping_fall: float = DAMPING_FALL,
) -> Solution:
    """Minimise ``evaluate(θ).cost`` by Levenberg–Marquardt inside ``[low, high]``.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(θ, jacobian)`` → a [`Point`][pfields.calibration.solver.Point]; its
        ``system()`` must be available when ``jacobian`` is True.
    theta0 : ndarray, shape (P,)
        Start (clipped into the bounds).
    low, high : ndarray, shape (P,)
        Bounds (``±inf`` for none).
    max_nfev : int
        Budget of residual evaluations.
    tolerance : float
        ``ftol = xtol = gtol``.
    jacobian_with_residuals : bool
        Evaluate the Jacobian at every trial point (cheap when it is analytic) instead of
        only at accepted ones.
    start : Point, optional
        ``evaluate(theta0, True)`` if already known.
    exact_cost : float, optional
        A cost at or below which the fit is exact (residuals at rounding level): the solve
        stops there (status 4) instead of following a valley of the cost down to rounding.
    damping_fall : float, optional
        The most ``μ`` falls after an accepted step (default ``DAMPING_FALL``, Nielsen's 1/3).

    Returns
    -------
    Solution
    """
    theta = np.clip(np.asarray(theta0, dtype=np.float64), low, high)
    point = start if start is not None else evaluate(theta, True)
    nfev = njev = 1 if start is None else 0
    if not math.isfinite(point.cost):
        return Solution(theta, point, -1, _MESSAGES[-1], nfev, njev)
    mu, nu = INITIAL_DAMPING, 2.0
    status = 0
    while True:
        system = point.system()
        if system is None:  # pragma: no cover - evaluate honours jacobian=True
            raise RuntimeError("evaluate(θ, True) returned a point without its system")
        g = system.gradient()
        diag = system.diagonal()
        if point.cost <= exact_cost:
            status = 4
            break
        if point.cost == 0.0 or _gradient_small(g, diag, point.cost, tolerance):
            status = 1
            break
        if nfev >= max_nfev:
            status = 0
            break
        free = ~(((theta <= low) & (g > 0)) | ((theta >= high) & (g < 0)))
        newton = system.solve(0.0, free)
        if newton is not None:
            # the Newton decrement: the most a full step could still gain
            decrement = -(float(g @ newton) + 0.5 * system.curvature(newton))
            if 0 <= decrement < tolerance * point.cost:
                status = 2
                break
        step = system.solve(mu, free)
        if step is None:
            mu, nu = mu * nu, nu * 2
            if mu > 1e30:
                status = 3
                break
            continue
        trial = np.clip(theta + step, low, high)
        step = trial - theta
        predicted = -(float(g @ step) + 0.5 * system.curvature(step))
        candidate = evaluate(trial, jacobian_with_residuals)
        nfev += 1
        njev += int(jacobian_with_residuals)
        step_norm = float(np.linalg.norm(step))
        small_step = step_norm < tolerance * (tolerance + float(np.linalg.norm(theta)))
        reduction = point.cost - candidate.cost
        if math.isfinite(candidate.cost) and reduction > 0 and candidate.system() is None:
            # a trial's cost may be a bound of the exact one, or (at a fold of the model's
            # domain) not: the step is taken only if the exact cost is lower too
            candidate = evaluate(trial, True)
            njev += 1
            reduction = point.cost - candidate.cost
        if math.isfinite(candidate.cost) and reduction > 0:
            ratio = reduction / predicted if predicted > 0 else 1.0
            fall = max(damping_fall, 1.0 - (2.0 * ratio - 1.0) ** 3)
            if nu > 2.0:  # right after a rejected step: no fall (the module's docstring)
                fall = max(fall, 1.0)
            mu *= fall
            nu = 2.0
            converged_cost = reduction < tolerance * point.cost and ratio > 0.25
            theta = trial
            point = candidate
            if converged_cost:
                status = 2
                break
            if small_step:
                status = 3
                break
        else:
            if small_step or _blocked(step, system, point.cost, tolerance):
                status = 3
                break
            mu, nu = mu * nu, nu * 2
    if status > 0:
        theta = _polish(theta, point, low, high)
    return Solution(theta, point, status, _MESSAGES[status], nfev, njev)


def _polish(theta: F64, point: Point, low: F64, high: F64) -> F64:
    """``θ`` plus the Newton step of the converged point's quadratic model.

    At convergence that step is below the tolerance, and the model is accurate there: it
    costs no evaluation and takes clean fields from ~1e-10 to rounding (and noisy ones a
    convergence factor closer to the minimum). ``point`` stays the one evaluated.
    """
    system = point.system()
    if system is None:
        return theta
    g = system.gradient()
    free = ~(((theta <= low) & (g > 0)) | ((theta >= high) & (g < 0)))
    newton = system.solve(0.0, free)
    if newton is None or not -(float(g @ newton) + 0.5 * system.curvature(newton)) >= 0:
        return theta
    # only a step the converged point's model can vouch for: small, inside the bounds (a
    # near-singular direction gives a tiny decrement with a huge step, e.g. a double
    # sphere's ξ, α and focal sent to the corner of their domain, unevaluated)
    if not bool(np.all(np.abs(newton) <= POLISH_STEP * np.maximum(1.0, np.abs(theta)))):
        return theta
    out: F64 = theta + newton
    if bool(np.any(out < low) or np.any(out > high)):
        return theta
    return out


def _blocked(step: F64, system: NormalSystem, cost: float, tolerance: float) -> bool:
    """A rejected step below the tolerance in the metric of the cost's curvature.

    ``½ δᵀ H δ < tol · cost``: the step the Newton decrement would call converged, so a
    shorter one — every step the damping can still propose — moves ``θ`` by less than the
    tolerance in the units of its own uncertainty (``H`` is the fit's information). A
    smooth cost does not reject such a step; one that rises within it is not smooth there:
    a pixel turning invisible at a fold of the model's domain (the cost jumps by the unseen
    residual), or rounding. The minimum is then at that wall, and the solve has reached it.
    """
    curvature = system.curvature(step)
    return math.isfinite(curvature) and 0.0 <= 0.5 * curvature < tolerance * cost


def _gradient_small(g: F64, diag: F64, cost: float, tolerance: float) -> bool:
    """``max |g_i| / √(H_ii · 2 cost) < tol``: each column nearly orthogonal to the residuals."""
    scale = np.sqrt(np.maximum(diag, 0.0) * 2.0 * cost)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(scale > 0, np.abs(g) / scale, np.where(g == 0, 0.0, np.inf))
    return bool(np.max(ratio, initial=0.0) < tolerance)
