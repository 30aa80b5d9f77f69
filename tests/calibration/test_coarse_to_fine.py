"""Fewer and cheaper evaluations for the zoo (issue 25, item 1), each against the exact route.

- A solver's trial residuals of the generic route (``trial=True``) bound the exact ones:
  ``|r_trial| ≥ |r_exact|`` everywhere, equal wherever the warm unprojection converged,
  ``INVISIBLE_RESIDUAL`` where it did not (forced here by a one-step Newton budget, so the
  bound differs from the exact residuals and the test can fail).
- The Jacobian at an accepted trial, built from the trial's rays (``implicit._State``),
  equals the Jacobian of a cold evaluation (the model's own unprojection) to rounding.
- Warm unprojection that iterates only the unconverged samples reproduces the model's own
  rays to 1e-12.
- The unified and equirectangular fits solve on the start grid first: a clean field takes at
  most two full-grid evaluations (it took 19–20) and comes back exactly; on noisy fields
  the fit ends at the same minimum as the full-grid solve from the same closed-form start.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field, warm
from pfields.calibration import fit as fit_module
from pfields.calibration.implicit import _STATE, _state_key, implicit_residuals
from pfields.calibration.prepare import ROUNDING_FIT, TOLERANCE, best_starts
from pfields.calibration.problem import INVISIBLE_RESIDUAL, Samples

from .conftest import setup_of
from .test_implicit import ZOO as IMPLICIT_ZOO

#: Cameras of the zoo of ``test_implicit.py`` (the models whose fit paths changed here).
ZOO = {
    name: IMPLICIT_ZOO[name]
    for name in (
        "UNIFIED",
        "EQUIRECTANGULAR",
        "SIMPLE_RADIAL",
        "OPENCV",
        "FOV",
        "OPENCV_FISHEYE",
        "THIN_PRISM_FISHEYE",
        "RAD_TAN_THIN_PRISM_FISHEYE",
    )
}


def _fresh(samples: Samples) -> Samples:
    """The same samples without their warm rays and remembered residuals."""
    return dataclasses.replace(samples, warm={})


@pytest.mark.parametrize("name", ["OPENCV", "RAD_TAN_THIN_PRISM_FISHEYE"])
def test_trial_residuals_bound_the_exact_ones(name, monkeypatch):
    cam, estimate = ZOO[name]
    setup = setup_of(pf.perspective_field(cam), cam.model, estimate=estimate)
    problem, samples = setup.problem, setup.samples
    theta = problem.pack_camera(cam)
    implicit_residuals(problem, samples, theta, jacobian=True)  # the last rays, at θ
    moved = theta.copy()
    moved[2] += 0.01  # the focal 1 % longer, the roll 0.3° more
    moved[0] += 0.005
    exact = implicit_residuals(problem, _fresh(samples), moved)[0]  # the model's own route
    monkeypatch.setattr(warm, "WARM_STEPS", 2)  # too few for some samples from 1 % off
    bound = implicit_residuals(problem, samples, moved, trial=True)[0]
    lost = np.abs(bound - exact) > 1e-12
    assert 0.05 < lost.mean() < 0.95  # the bound is not the exact residuals here
    assert np.all(np.abs(bound) >= np.abs(exact) - 1e-12)
    weights = np.concatenate([samples.sqrt_up, samples.sqrt_latitude])
    np.testing.assert_array_equal(bound[lost], INVISIBLE_RESIDUAL * weights[lost])
    # nothing of the bound is kept as the exact residuals or as the Jacobian's start
    monkeypatch.setattr(warm, "WARM_STEPS", 10)
    assert _state_key(problem, problem.raw(moved)) not in samples.warm.get(_STATE, {})
    again = implicit_residuals(problem, samples, moved)[0]
    np.testing.assert_allclose(again, exact, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["OPENCV", "OPENCV_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE", "FOV"])
def test_the_jacobian_from_a_trials_rays_equals_a_cold_one(name):
    cam, estimate = ZOO[name]
    setup = setup_of(pf.perspective_field(cam), cam.model, estimate=estimate)
    problem, samples = setup.problem, setup.samples
    theta = problem.pack_camera(cam)
    implicit_residuals(problem, samples, theta, jacobian=True)
    moved = theta.copy()
    moved[0] += 1e-3
    moved[2] += 1e-3  # a longer focal: every sample stays in view
    r_trial = implicit_residuals(problem, samples, moved, trial=True)[0]
    assert _state_key(problem, problem.raw(moved)) in samples.warm[_STATE]  # for the Jacobian
    r, jac = implicit_residuals(problem, samples, moved, jacobian=True)
    r_cold, jac_cold = implicit_residuals(problem, _fresh(samples), moved, jacobian=True)
    assert jac is not None
    assert jac_cold is not None
    np.testing.assert_array_equal(r, r_trial)
    np.testing.assert_allclose(r, r_cold, rtol=0, atol=1e-12)
    scale = np.abs(jac_cold).max(axis=0)
    assert np.all(np.abs(jac - jac_cold).max(axis=0) <= 1e-8 * scale)


@pytest.mark.parametrize("name", ["SIMPLE_RADIAL", "OPENCV_FISHEYE", "THIN_PRISM_FISHEYE"])
def test_warm_rays_of_the_unconverged_samples_equal_the_models_own(name):
    cam, _ = ZOO[name]
    w, h = cam.width, cam.height
    ys, xs = np.mgrid[0.5:h:4, 0.5:w:4]
    xy = np.stack([xs.ravel(), ys.ravel()], axis=1)
    ones = np.ones(xy.shape[0])
    samples = Samples(
        xy, np.tile([0.0, -1.0], (xy.shape[0], 1)), np.zeros(xy.shape[0]), ones, ones, ones
    )
    rx, ry, rz, valid = cam._unproject_c(samples.x, samples.y)
    near = cam.replace(fx=cam.fx * 1.02, fy=cam.fy * 1.02)
    nx, ny, nz, nvalid = near._unproject_c(samples.x, samples.y)
    keep = np.asarray(valid) & np.asarray(nvalid)
    samples = Samples(xy[keep], samples.up[keep], samples.latitude[keep], *(ones[keep],) * 3)
    samples.warm[type(cam)] = ((nx[keep], ny[keep], nz[keep]), np.ones(keep.sum(), bool))
    found = warm.warm_rays(cam, samples, type(cam))
    assert found is not None
    (wx, wy, wz), ok = found
    assert ok.all()
    for got, want in ((wx, rx[keep]), (wy, ry[keep]), (wz, rz[keep])):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def _full_grid_evaluations(monkeypatch) -> list[int]:
    counts: list[int] = []
    original = fit_module.ImageFit.evaluate

    def counted(self, theta, jacobian, **kw):
        counts.append(self.samples.count)
        return original(self, theta, jacobian, **kw)

    monkeypatch.setattr(fit_module.ImageFit, "evaluate", counted)
    return counts


@pytest.mark.parametrize("name", ["UNIFIED", "EQUIRECTANGULAR"])
def test_a_clean_analytic_fit_solves_on_the_start_grid_first(name, monkeypatch):
    cam, _ = ZOO[name]
    field = pf.perspective_field(cam)
    counts = _full_grid_evaluations(monkeypatch)
    res = calibrate(field, model=cam.model)
    full = max(counts)
    assert sum(c == full for c in counts) <= 2  # it took 19–20 on the full grid
    assert min(counts) < full / 4  # and solved on the start grid before
    got = res.camera
    assert res.success
    assert got is not None
    assert abs(math.degrees(math.remainder(got.roll - cam.roll, 2 * math.pi))) < 1e-5
    assert abs(math.degrees(got.pitch - cam.pitch)) < 1e-5
    assert got.fy == pytest.approx(cam.fy, rel=1e-6)


@pytest.mark.parametrize("name", ["UNIFIED", "EQUIRECTANGULAR"])
@pytest.mark.parametrize("seed", [1, 2])
def test_a_noisy_analytic_fit_ends_at_the_full_grids_minimum(name, seed):
    cam, _ = ZOO[name]
    noisy = perturb_field(pf.perspective_field(cam), seed)
    res = calibrate(noisy, model=cam.model)
    # the reference: the full grid alone, from the same closed-form start (the old route)
    setup = setup_of(noisy, cam.model)
    start = dataclasses.replace(setup, start=None)
    (theta0,) = best_starts(start)
    reference = setup.fit.solve(theta0, 200, TOLERANCE, ROUNDING_FIT)
    assert reference.status > 0
    theta = setup.problem.pack_camera(res.camera)
    assert res.cost == pytest.approx(reference.point.cost, rel=1e-9)
    np.testing.assert_allclose(theta, reference.theta, rtol=1e-5, atol=1e-5)
