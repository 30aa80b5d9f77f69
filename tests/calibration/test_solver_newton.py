"""The solver near its minimum: the exact loss curvature, the undamped Newton step.

``DenseSystem``'s Newton step (``μ = 0``) uses ``H + negative`` (the curvature the
clipping of the weights left out) exactly when ``H + 2 negative`` is positive definite, its
damped steps ``H``; ``levenberg_marquardt`` takes the undamped Newton step once the Newton
decrement is below ``NEWTON_DECREMENT`` of the cost (one step to the minimum of a
quadratic), never right after a rejected trial. On a noisy every-pixel pinhole fit the
solve ends within 1e-5 standard errors of the cost's true minimiser (Newton's method with
the Hessian by central differences of the gradient, the residuals' second derivatives
included), with at most the three evaluations of the full grid it took before.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, fit, perturb_field, solver
from pfields.calibration.solver import NEWTON_DECREMENT, DenseSystem, levenberg_marquardt

from .conftest import setup_of


def test_the_newton_step_adds_the_clipped_curvature_when_safe() -> None:
    h = np.array([[4.0, 1.0], [1.0, 3.0]])
    g = np.array([1.0, -1.0])
    free = np.ones(2, dtype=bool)
    v = np.array([1.0, 0.5])  # vᵀH⁻¹v = 3/11: H + 2c vvᵀ is definite for c < 11/6
    small = -0.4 * np.outer(v, v)
    system = DenseSystem(h, g, small)
    np.testing.assert_array_equal(system.exact, h + small)
    np.testing.assert_allclose(system.solve(0.0, free), -np.linalg.solve(h + small, g), rtol=1e-14)
    damped = system.solve(0.1, free)  # damped steps: the Gauss–Newton H
    d = np.diag(np.diagonal(h))
    np.testing.assert_allclose(damped, -np.linalg.solve(h + 0.1 * d, g), rtol=1e-14)
    assert system.curvature(damped) == pytest.approx(damped @ h @ damped, rel=1e-14)
    np.testing.assert_array_equal(system.diagonal(), np.diagonal(h))  # the gradient test's
    large = -2.5 * np.outer(v, v)
    assert np.linalg.eigvalsh(h + 2 * large).min() < 0 < np.linalg.eigvalsh(h + large).min()
    np.testing.assert_array_equal(DenseSystem(h, g, large).exact, h)
    np.testing.assert_array_equal(DenseSystem(h, g).exact, h)


@dataclasses.dataclass
class _Quadratic:
    """``½ (θ − θ*)ᵀ A (θ − θ*) + c``: its points and a record of where it was evaluated."""

    a: np.ndarray
    minimum: np.ndarray
    floor: float
    seen: list[np.ndarray] = dataclasses.field(default_factory=list)

    def __call__(self, theta: np.ndarray, jacobian: bool) -> _QuadraticPoint:
        self.seen.append(theta.copy())
        d = theta - self.minimum
        return _QuadraticPoint(self, float(0.5 * d @ self.a @ d) + self.floor, self.a @ d)


@dataclasses.dataclass
class _QuadraticPoint:
    problem: _Quadratic
    cost: float
    grad: np.ndarray

    def system(self) -> DenseSystem:
        return DenseSystem(self.problem.a, self.grad)


def _solve(problem: _Quadratic, theta0: np.ndarray) -> solver.Solution:
    inf = np.full(theta0.shape, np.inf)
    return levenberg_marquardt(
        problem, theta0, -inf, inf, max_nfev=50, tolerance=1e-10, jacobian_with_residuals=True
    )


def test_near_the_minimum_the_step_is_newtons() -> None:
    a = np.array([[3.0, 1.0, 0.2], [1.0, 2.0, 0.1], [0.2, 0.1, 1.0]])
    minimum = np.array([0.3, -1.2, 2.0])
    start = minimum + np.array([2e-4, -1e-4, 3e-4])
    problem = _Quadratic(a, minimum, floor=10.0)
    decrement = 0.5 * (start - minimum) @ a @ (start - minimum)
    assert 1e-10 * 10.0 < decrement < NEWTON_DECREMENT * 10.0
    solution = _solve(problem, start)
    assert solution.nfev == 2  # the start, then the minimum itself: decrement 0
    np.testing.assert_allclose(problem.seen[1], minimum, rtol=0, atol=1e-15)
    # far from it (decrement above NEWTON_DECREMENT of the cost): the damped step
    far = _Quadratic(a, minimum, floor=1e-3)
    _solve(far, start)
    assert np.abs(far.seen[1] - minimum).max() > 1e-8


def test_no_undamped_step_right_after_a_rejected_trial(monkeypatch) -> None:
    """A trial that raised the cost: the next steps are the damped ones until one is
    accepted (else the same rejected Newton step would be tried for ever)."""
    a = np.eye(2)
    minimum = np.array([1.0, 2.0])
    problem = _Quadratic(a, minimum, floor=10.0)
    calls = []

    def evaluate(theta: np.ndarray, jacobian: bool) -> _QuadraticPoint:
        point = problem(theta, jacobian)
        calls.append(theta.copy())
        if len(calls) == 2:  # the first trial (the Newton step): rejected
            return dataclasses.replace(point, cost=math.inf)
        return point

    inf = np.full(2, np.inf)
    start = minimum + 1e-4
    solution = levenberg_marquardt(
        evaluate, start, -inf, inf, max_nfev=50, tolerance=1e-10, jacobian_with_residuals=True
    )
    assert solution.status > 0
    np.testing.assert_allclose(calls[1], minimum, atol=1e-15)  # the Newton step, rejected
    assert np.abs(calls[2] - minimum).max() > 1e-9  # then a damped one


def _true_minimiser(fitted: fit.ImageFit, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Newton's method on the robust cost with the Hessian by central differences of the
    gradient (the residuals' second derivatives included); and the Hessian there."""

    def gradient(t: np.ndarray) -> np.ndarray:
        system = fitted.evaluate(t, True).system()
        assert system is not None
        return system.gradient()

    steps = np.array([1e-6, 1e-6, 1e-6, 1e-4, 1e-4])
    for _ in range(3):
        hessian = np.array(
            [
                (gradient(theta + e) - gradient(theta - e)) / (2 * h)
                for e, h in zip(np.diag(steps), steps, strict=True)
            ]
        )
        hessian = 0.5 * (hessian + hessian.T)
        theta = theta - np.linalg.solve(hessian, gradient(theta))
    return theta, hessian


def test_a_noisy_every_pixel_fit_ends_at_the_true_minimum(monkeypatch) -> None:
    size = 160
    cam = pf.Pinhole.from_degrees(
        size, size, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=0.45 * size, cy=0.55 * size
    )
    field = perturb_field(pf.perspective_field(cam), 0, sigma_px=size / 40)
    counts = []
    original = fit.ImageFit.solve

    def counted(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        solution = original(self, *args, **kwargs)
        counts.append((self.samples.count, solution.nfev))
        return solution

    monkeypatch.setattr(fit.ImageFit, "solve", counted)
    result = calibrate(field, max_pixels=None)
    monkeypatch.undo()
    assert result.success
    setup = setup_of(field, max_pixels=None)
    full = [nfev for count, nfev in counts if count == setup.samples.count]
    assert len(full) == 1
    assert full[0] <= 3  # the coarse minimum, two Newton steps (a damped one before)
    theta = setup.problem.pack_camera(result.camera)
    best, hessian = _true_minimiser(setup.fit, theta)
    stderr = np.sqrt(np.diag(np.linalg.inv(hessian)))
    assert np.abs((theta - best) / stderr).max() < 1e-5
