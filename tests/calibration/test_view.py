"""The view diagnostics' latitudes from the fitted point's residuals (``diagnostics._view``).

``_fitted_latitudes`` reads the fitted camera's latitudes from the fit's own latitude
residuals (linearised in the solver's last, polishing step) instead of unprojecting the
samples again; checked against the fitted camera's own field (``perspective_at``: an
independent route) on noisy fields of several models, to 1e-7 rad (the linearisation's
second-order error; 1e-12 where the step is 0), with the camera's own route made to fail
so that the residuals' route is the one tested; pixels the camera does not see (the
residual ``INVISIBLE_RESIDUAL``) are left out; with no latitude weight (``up_weight = 1``)
the camera's own field is used. ``edge_rays.edge_vfov`` (the vfov of the warning, from the
edge rays that the vfov's standard error unprojected) against ``centered_vfov`` to 1e-14.

(Not the thin-prism fisheyes: on their noisy fields the warm unprojection of the residuals
accepts a few rim samples beyond the fold that the model's own unprojection calls unseen.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import diagnostics, perturb_field
from pfields.calibration.diagnostics import _fitted_latitudes
from pfields.calibration.edge_rays import edge_rays, edge_vfov
from pfields.calibration.prepare import Fitted, Setup, best_starts, solve_image
from pfields.calibration.problem import INVISIBLE_RESIDUAL
from pfields.cameras import IntrinsicCamera, centered_vfov
from pfields.fields import perspective_at

from .conftest import setup_of
from .test_implicit import ZOO


def _no_own_field(*args: object, **kwargs: object) -> None:
    raise AssertionError("the residuals' route was expected")


def _fitted(name: str, **changes: object) -> tuple[Setup, Fitted, IntrinsicCamera]:
    cam, estimate = ZOO[name]
    field = perturb_field(pf.perspective_field(cam), 1)
    setup = setup_of(field, cam.model, estimate=estimate, **changes)
    _, fitted = solve_image(setup, best_starts(setup))
    assert fitted is not None
    return setup, fitted, setup.problem.camera(fitted.theta)


def _own_latitudes(setup: Setup, camera: pf.Camera) -> np.ndarray:
    with np.errstate(all="ignore"):
        field = perspective_at(camera, setup.samples.xy)
    out: np.ndarray = field.latitude[field.valid]
    return out


MODELS = ["PINHOLE", "UNIFIED", "OPENCV", "EUCM", "OPENCV_FISHEYE", "DOUBLE_SPHERE"]


@pytest.mark.parametrize("name", MODELS)
def test_latitudes_from_the_residuals_are_the_cameras_own(
    name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    setup, fitted, camera = _fitted(name)
    with monkeypatch.context() as patch:
        patch.setattr(diagnostics, "perspective_at", _no_own_field)
        got = _fitted_latitudes(setup, fitted, camera)
    want = _own_latitudes(setup, camera)
    assert got.shape == want.shape
    # the noise moves them off the observed latitudes: not a copy of the input
    assert np.abs(got - setup.samples.latitude).max() > 1e-3
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)


def test_unseen_samples_are_left_out(monkeypatch: pytest.MonkeyPatch) -> None:
    setup, fitted, camera = _fitted("OPENCV")
    n = setup.samples.count
    residuals = fitted.point.residuals.copy()
    unseen = np.arange(0, n, 7)
    residuals[n + unseen] = INVISIBLE_RESIDUAL * setup.samples.sqrt_latitude[unseen]
    point = dataclasses.replace(fitted.point, residuals=residuals)
    with monkeypatch.context() as patch:
        patch.setattr(diagnostics, "perspective_at", _no_own_field)
        got = _fitted_latitudes(setup, dataclasses.replace(fitted, point=point), camera)
    seen = np.ones(n, dtype=bool)
    seen[unseen] = False
    with np.errstate(all="ignore"):
        want = perspective_at(camera, setup.samples.xy[seen]).latitude
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7)


def test_without_latitude_weights_the_cameras_own_field() -> None:
    setup, fitted, camera = _fitted("OPENCV", up_weight=1.0)
    assert not np.any(setup.samples.sqrt_latitude > 0)
    got = _fitted_latitudes(setup, fitted, camera)
    np.testing.assert_allclose(got, _own_latitudes(setup, camera), rtol=0, atol=1e-12)


def test_a_point_far_from_the_fit_is_not_read() -> None:
    setup, fitted, camera = _fitted("PINHOLE")
    moved = fitted.point.theta.copy()
    moved[1] += 0.1  # pitch: beyond the linear model's reach
    point = dataclasses.replace(fitted.point, theta=moved)
    got = _fitted_latitudes(setup, dataclasses.replace(fitted, point=point), camera)
    np.testing.assert_allclose(got, _own_latitudes(setup, camera), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", [*MODELS, "FULL_OPENCV", "THIN_PRISM_FISHEYE"])
def test_edge_vfov_is_the_centered_vfov(name: str) -> None:
    cam, _ = ZOO[name]
    assert isinstance(cam, IntrinsicCamera)
    assert edge_vfov(cam) == pytest.approx(centered_vfov(cam), rel=1e-14, abs=1e-14)
    # kept: the second call reads the same rays
    first = edge_rays(cam)
    assert first is not None
    assert edge_rays(cam) is first


def test_edge_vfov_where_a_ray_is_undefined() -> None:
    # a fisheye whose image circle does not reach the top and bottom edges: NaN as
    # centered_vfov says
    cam = pf.KannalaBrandt.from_fov(160, 120, 2.4, k1=0.04, k2=-0.01, k3=0.002, k4=-5e-4)
    small = dataclasses.replace(cam, fx=cam.fx / 4, fy=cam.fy / 4)
    assert edge_rays(small) is None
    assert math.isnan(centered_vfov(small)) == math.isnan(edge_vfov(small))
