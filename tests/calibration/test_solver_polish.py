"""The solver's final Newton step: taken when small and inside the bounds, else not."""

from __future__ import annotations

import dataclasses

import numpy as np

from pfields.calibration.solver import POLISH_STEP, DenseSystem, _polish


@dataclasses.dataclass
class _Point:
    hessian: np.ndarray
    grad: np.ndarray
    cost: float = 1.0

    def system(self) -> DenseSystem:
        return DenseSystem(self.hessian, self.grad)


def test_a_small_newton_step_is_taken() -> None:
    h = np.array([[2.0, 0.1], [0.1, 1.0]])
    step = np.array([1e-6, -2e-6])
    point = _Point(h, -h @ step)
    theta = np.array([0.3, 4.0])
    out = _polish(theta, point, np.full(2, -np.inf), np.full(2, np.inf))
    np.testing.assert_allclose(out, theta + step, atol=1e-15)


def test_a_huge_step_along_a_near_singular_direction_is_not_taken() -> None:
    """A decrement of 1e-8 with a step of 10 in a direction the Hessian barely sees (the
    double sphere's ξ, α and focal correlated at 1.000): no evaluation vouches for it."""
    direction = np.array([1.0, -1.0]) / np.sqrt(2.0)
    h = np.outer([1.0, 1.0], [1.0, 1.0]) + 1e-10 * np.outer(direction, direction)
    step = 10.0 * direction
    point = _Point(h, -h @ step)
    assert 0 < 0.5 * step @ h @ step < 1e-8
    theta = np.array([0.5, 3.7])
    assert np.abs(step).max() > POLISH_STEP * 4.0
    out = _polish(theta, point, np.full(2, -np.inf), np.full(2, np.inf))
    np.testing.assert_array_equal(out, theta)


def test_a_step_out_of_the_bounds_is_not_clipped_into_them() -> None:
    h = np.eye(2)
    step = np.array([1e-4, 0.0])
    point = _Point(h, -h @ step)
    theta = np.array([1.0, 0.0])
    out = _polish(theta, point, np.array([-np.inf, -np.inf]), np.array([1.00005, np.inf]))
    np.testing.assert_array_equal(out, theta)
