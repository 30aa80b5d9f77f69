"""The generic calibration route against the analytic plugins it stands in for.

The generic plugin (pfields.calibration.base.ModelCalibration) computes residuals from the
camera's own field and a central-difference Jacobian; on the models that have analytic
plugins both must agree: residuals to 1e-12 rad, Jacobians to 1e-6 relative (the issue's
bound; central differences of step 1e-6 err by ~1e-10 here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.calibration import ModelCalibration, calibration_for
from pfields.calibration.problem import Problem, Samples

GENERIC = ModelCalibration()


def problem_and_samples(cam, rng, separate, estimate_pp):
    own = tuple(p.name for p in cam.parameters)
    free_pp = estimate_pp and not cam.gauge_parameters
    problem = Problem(
        type(cam), cam.width, cam.height, separate, free_pp, estimate_pp, cam.cx, cam.cy, own=own
    )
    xy = rng.uniform(0, 1, (40, 2)) * [cam.width, cam.height]
    truth = pf.perspective_at(cam, xy)
    other = cam.replace(roll=cam.roll + 0.05, fx=cam.fx * 1.05, fy=cam.fy * 1.05)
    obs = pf.perspective_at(other, xy)
    ok = obs.valid & truth.valid & (np.abs(truth.latitude) < math.radians(80))
    w = rng.uniform(0.5, 2.0, int(ok.sum()))
    samples = Samples(xy[ok], obs.up[ok], obs.latitude[ok], np.sqrt(w), np.sqrt(w * 0.5), w)
    return problem, samples


@pytest.mark.parametrize("model", ["pinhole", "unified", "equirectangular"])
@pytest.mark.parametrize("separate", [False, True])
@given(data=st.data(), seed=st.integers(0, 2**16), estimate_pp=st.booleans())
@settings(max_examples=15)
def test_generic_route_equals_the_analytic_plugin(model, separate, data, seed, estimate_pp):
    cam = data.draw(pft.cameras([model], min_size=12, max_size=24, vfov=(0.5, 2.0)))
    plugin = calibration_for(type(cam))
    assert plugin.analytic
    problem, samples = problem_and_samples(cam, np.random.default_rng(seed), separate, estimate_pp)
    theta = problem.pack_camera(cam)
    analytic, jac = plugin.residuals(problem, samples, theta, jacobian=True)
    generic, fd = GENERIC.residuals(problem, samples, theta, jacobian=True)
    np.testing.assert_allclose(generic, analytic, atol=1e-12)
    scale = np.abs(jac).max(axis=0) + 1e-3
    assert (np.abs(fd - jac).max(axis=0) / scale).max() < 1e-6


def test_models_without_a_plugin_get_the_generic_one():
    sub = type("Sub", (pf.Pinhole,), {"model": "sub"})  # a model of its own, no plugin
    assert type(calibration_for(sub)) is ModelCalibration
    assert type(calibration_for(pf.Pinhole)) is not ModelCalibration
    with pytest.raises(pf.InvalidInputError, match="cannot be calibrated"):
        calibration_for(pf.Warped)
