"""The solver at a wall of the cost: a pixel turning invisible at a fold of the model's domain.

Near a fold of a lens's distortion a pixel's ray moves ever faster as the fold comes
closer, so its residual falls steeply, and beyond the fold the pixel is unseen: its
residual jumps to the largest there is. A fit can end at such a wall (the cost's minimum
on the visible side is its limit there). These problems have one: a quadratic whose
minimum lies beyond ``θ_0 = WALL``, the cost jumping by ``JUMP`` there. The solver must
end at the wall as converged, within a bounded number of evaluations, and — where a
trial's cost is cheaper than the exact one and wrong at the wall (the trial's warm
unprojection finds a ray the model's own route calls unseen) — never take a step that
raises the exact cost.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pfields.calibration.solver import DenseSystem, levenberg_marquardt

WALL = 1.0
JUMP = 10.0
#: The smooth part: ``½ ‖A θ − b‖²`` with its minimum at ``(2, −1)``, beyond the wall.
A = np.array([[1.0, 0.3], [0.2, 1.5], [0.5, -0.4]])
B = A @ np.array([2.0, -1.0]) + np.array([0.05, -0.02, 0.01])
TOLERANCE = 1e-10


@dataclasses.dataclass(frozen=True)
class _Point:
    cost: float
    normal: DenseSystem | None

    def system(self) -> DenseSystem | None:
        return self.normal


def smooth(theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """The quadratic's cost, gradient and Hessian."""
    r = A @ theta - B
    return 0.5 * float(r @ r), A.T @ r, A.T @ A


def exact_cost(theta: np.ndarray) -> float:
    """The smooth cost, plus ``JUMP`` beyond the wall."""
    return smooth(theta)[0] + (JUMP if theta[0] > WALL else 0.0)


class Problem:
    """The walled quadratic; ``trial_blind``: trials do not see the wall within ``blind``."""

    def __init__(self, trial_blind: float = 0.0) -> None:
        self.blind = trial_blind
        self.exact: list[tuple[np.ndarray, float]] = []
        self.trials = 0

    def evaluate(self, theta: np.ndarray, jacobian: bool) -> _Point:
        cost, g, h = smooth(theta)
        if jacobian:
            cost = exact_cost(theta)
            self.exact.append((theta.copy(), cost))
            return _Point(cost, DenseSystem(h, g))
        self.trials += 1
        # a trial beyond the wall by less than ``blind`` misses the jump (cheaper than
        # the exact cost: not a bound there)
        if theta[0] > WALL + self.blind:
            cost += JUMP
        return _Point(cost, None)


def solve(problem: Problem, max_nfev: int = 200) -> tuple[np.ndarray, int, int]:
    solution = levenberg_marquardt(
        problem.evaluate,
        np.array([0.0, 0.0]),
        np.full(2, -np.inf),
        np.full(2, np.inf),
        max_nfev=max_nfev,
        tolerance=TOLERANCE,
        jacobian_with_residuals=False,
    )
    return solution.theta, solution.status, solution.nfev


def test_the_solve_ends_at_the_wall_as_converged() -> None:
    """Converged at the wall, in fewer evaluations than the Euclidean step test needed.

    The distance left to the wall is below the tolerance in the metric of the curvature
    (``½ H₀₀ (WALL − θ₀)² ≤ tol · cost``: in the units of ``θ₀``'s uncertainty). The
    solve does not slide along the wall to the smooth cost's minimum on it (``θ₁ =
    −0.848``; it ends near −0.45): a step into the wall is rejected whatever its share
    along it — Levenberg–Marquardt has no notion of a wall's normal; the solver before
    ``_blocked`` ended at the same point (status 2, after 64 evaluations).
    """
    problem = Problem()
    theta, status, nfev = solve(problem)
    assert status > 0, "ended out of budget at a wall"
    assert theta[0] <= WALL
    h = A.T @ A
    assert 0.5 * h[0, 0] * (WALL - theta[0]) ** 2 <= TOLERANCE * exact_cost(theta)
    assert nfev <= 40


def test_a_longer_budget_ends_at_the_same_point() -> None:
    """Converged means converged: ten times the budget changes nothing."""
    short, status_short, _ = solve(Problem(), max_nfev=200)
    long, status_long, _ = solve(Problem(), max_nfev=2000)
    assert status_short == status_long > 0
    np.testing.assert_array_equal(short, long)


@pytest.mark.parametrize("blind", [1e-6, 1e-3, 0.1])
def test_a_trial_cheaper_than_the_exact_cost_does_not_raise_it(blind: float) -> None:
    """A step is taken only where the exact cost falls (the trial misses the wall).

    Every exact evaluation is either taken (its cost below the current one) or not (at or
    above it), so the solve ends at the lowest exact cost it evaluated.
    """
    problem = Problem(trial_blind=blind)
    solution = levenberg_marquardt(
        problem.evaluate,
        np.array([0.0, 0.0]),
        np.full(2, -np.inf),
        np.full(2, np.inf),
        max_nfev=200,
        tolerance=TOLERANCE,
        jacobian_with_residuals=False,
    )
    assert solution.status > 0
    assert solution.theta[0] <= WALL
    costs = [cost for _, cost in problem.exact]
    assert solution.point.cost == min(costs)
    assert solution.point.cost < JUMP
