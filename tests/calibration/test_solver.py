"""The Levenberg–Marquardt solver: its losses, bounds and agreement with scipy.

The losses are checked against central differences of ``ρ``; the solver against
``scipy.optimize.least_squares`` (trf, the 0.1 solver) on the same residuals — the same
minimum to its tolerance — and on problems with a bound active.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.calibration.solver import DenseSystem, loss_weights, robust_rho
from pfields.testing.assertions import angle_difference

from .conftest import setup_of

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")


@pytest.mark.parametrize("loss", LOSSES)
def test_loss_derivatives_are_the_derivatives(loss: str) -> None:
    z = np.concatenate([np.linspace(0.01, 0.99, 40), np.linspace(1.01, 30.0, 40)])
    rho, d1, d2 = robust_rho(z, loss)
    h = 1e-6
    r_plus, d1_plus, _ = robust_rho(z + h, loss)
    r_minus, d1_minus, _ = robust_rho(z - h, loss)
    np.testing.assert_allclose(d1, (r_plus - r_minus) / (2 * h), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(d2, (d1_plus - d1_minus) / (2 * h), rtol=1e-5, atol=1e-8)
    assert np.all(rho >= 0)


@pytest.mark.parametrize("loss", LOSSES)
def test_loss_weights_agree_with_the_generic_formulas(loss: str) -> None:
    """The Huber and linear shortcuts equal ``ρ' + 2zρ''`` clipped at 0 and scipy's cost."""
    rng = np.random.default_rng(0)
    r = rng.normal(0, 0.08, 500)
    scale = 0.05
    cost, d1, curvature = loss_weights(r, loss, scale)
    z = (r / scale) ** 2
    rho, e1, e2 = robust_rho(z, loss)
    assert cost == pytest.approx(0.5 * scale**2 * rho.sum(), rel=1e-12)
    np.testing.assert_allclose(d1, e1, rtol=1e-12)
    np.testing.assert_allclose(curvature, np.maximum(e1 + 2 * z * e2, 0.0), atol=1e-12)


def test_dense_system_freezes_and_damps() -> None:
    h = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    g = np.array([1.0, -2.0, 0.5])
    system = DenseSystem(h, g)
    free = np.array([True, False, True])
    step = system.solve(0.0, free)
    assert step is not None
    assert step[1] == 0.0
    sub = np.ix_([0, 2], [0, 2])
    np.testing.assert_allclose(step[[0, 2]], -np.linalg.solve(h[sub], g[[0, 2]]))
    damped = system.solve(1.0, np.ones(3, bool))
    assert damped is not None
    np.testing.assert_allclose(damped, -np.linalg.solve(h + np.diag(np.diag(h)), g))
    assert system.curvature(step) == pytest.approx(float(step @ h @ step))


@pytest.mark.parametrize("loss", ["cauchy", "huber", "linear"])
def test_same_minimum_as_scipy_least_squares(loss: str) -> None:
    """With every pixel of a noisy field, the minimum is scipy's (trf) to 1e-3 stderr.

    scipy's ``least_squares`` was the solver of pfields 0.1. Both minimise the same robust
    cost of the same residuals; pfields stops when the cost can fall by less than 1e-10 of
    itself, which leaves each parameter within ~√(1e-10 · m) ≈ 1e-3 of its standard error
    of the exact minimum (``m`` residuals); scipy, run here to 1e-12, is ~100× closer.
    """
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=65, roll_deg=12, pitch_deg=-25, cx=35.0)
    noisy = perturb_field(pf.perspective_field(cam), 3, sigma_px=2.0)
    res = calibrate(noisy, loss=loss, max_pixels=None)
    assert res.success, res.message
    setup = setup_of(noisy, loss=loss, max_pixels=None)
    problem, plugin, samples = setup.problem, setup.plugin, setup.samples
    start = problem.pack_camera(res.camera) + np.array([0.02, -0.01, 0.05, 2.0, -1.0])
    reference = least_squares(
        lambda t: plugin.residuals(problem, samples, t)[0],
        start,
        jac=lambda t: plugin.residuals(problem, samples, t, jacobian=True)[1],
        method="trf",
        loss=loss,
        f_scale=math.radians(3),
        x_scale="jac",
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
    )
    theirs = problem.camera(reference.x)
    ours = res.camera
    se = res.stderr
    assert abs(float(angle_difference(ours.roll, theirs.roll))) < 1e-3 * se["roll"]
    assert abs(ours.pitch - theirs.pitch) < 1e-3 * se["pitch"]
    assert abs(ours.fx - theirs.fx) < 1e-3 * se["focal"]
    for name in ("cx", "cy"):
        assert abs(getattr(ours, name) - getattr(theirs, name)) < 1e-3 * se[name], name
    assert res.cost == pytest.approx(reference.cost, rel=1e-10)
    assert res.cost >= reference.cost * (1 - 1e-14)


def test_a_bound_is_reached_exactly() -> None:
    """A unified fit of a pinhole's field ends at the bound ξ = 0 (the pinhole)."""
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=5, pitch_deg=15, cx=30.0)
    res = calibrate(pf.perspective_field(cam), model="unified")
    assert res.success, res.message
    assert res.camera.xi < 1e-12  # type: ignore[attr-defined]
    assert abs(res.camera.fx - cam.fx) < 1e-6 * cam.fx
