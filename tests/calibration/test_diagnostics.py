"""The warnings of a result: degenerate views, weak parameters, insignificant distortion,
and the model check — for the built-in models and for a model defined in this file."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.cameras import IntrinsicCamera, Parameter, register_model, unregister_model


@dataclasses.dataclass(frozen=True)
class Division(IntrinsicCamera):
    """One-parameter division model: ``m_u = m_d / (1 + k |m_d|²)`` (COLMAP's SIMPLE_DIVISION).

    ``k = 0`` is the pinhole. Valid where the map from distorted to undistorted radius is
    increasing: ``1 + k r_d² > 0`` and ``1 − k r_d² > 0``.
    """

    model = "test_division"
    mirror_symmetric = True
    quarter_turn_symmetric = True
    parameters = (Parameter("k", low=-1.0, high=1.0, typical=(-0.2, 0.2), starts=(0.0, -0.2, 0.2)),)
    special_cases = ("pinhole",)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    def _project_c(self, sx, sy, sz):
        forward = sz > 0
        z = np.where(forward, sz, 1.0)
        ux, uy = sx / z, sy / z
        ru = np.hypot(ux, uy)
        disc = 1.0 - 4.0 * self.k * ru * ru
        ok = forward & (disc >= 0)
        rd = 2.0 * ru / (1.0 + np.sqrt(np.where(ok, disc, 1.0)))  # the root through r_d = r_u
        scale = np.where(ru > 0, rd / np.where(ru > 0, ru, 1.0), 1.0)
        ok &= 1.0 - self.k * rd * rd > 0
        return self.fx * ux * scale + self.cx, self.fy * uy * scale + self.cy, ok

    def _unproject_c(self, x, y):
        mx, my = (x - self.cx) / self.fx, (y - self.cy) / self.fy
        r2 = mx * mx + my * my
        den = 1.0 + self.k * r2
        ok = (den > 0) & (1.0 - self.k * r2 > 0)
        den = np.where(ok, den, 1.0)
        ux, uy = mx / den, my / den
        norm = np.sqrt(ux * ux + uy * uy + 1.0)
        return ux / norm, uy / norm, 1.0 / norm, ok


@pytest.fixture
def division():
    register_model(Division)
    yield Division.model
    unregister_model(Division.model)


def test_horizon_outside_and_narrow_view() -> None:
    cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=35, roll_deg=10, pitch_deg=40, cx=68.0)
    res = calibrate(perturb_field(pf.perspective_field(cam), 3, sigma_px=3.0))
    text = " | ".join(res.warnings)
    assert "horizon is not in the image" in text
    assert "narrow field of view" in text
    assert all(w in res.message for w in res.warnings)
    # the horizon in view, a wide view: neither
    cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=80, roll_deg=10, pitch_deg=5, cx=68.0)
    res = calibrate(perturb_field(pf.perspective_field(cam), 3, sigma_px=3.0))
    assert not any("horizon" in w or "narrow" in w for w in res.warnings), res.warnings


def test_vanishing_point_in_the_image() -> None:
    cam = pf.Pinhole.from_degrees(100, 80, vfov_deg=70, roll_deg=10, pitch_deg=75)
    res = calibrate(perturb_field(pf.perspective_field(cam), 1, sigma_px=2.0))
    assert any("vanishing point (zenith) is in the image" in w for w in res.warnings)
    down = cam.replace(pitch=-cam.pitch)
    res = calibrate(perturb_field(pf.perspective_field(down), 1, sigma_px=2.0))
    assert any("vanishing point (nadir)" in w for w in res.warnings)


def test_weak_and_correlated_parameters_are_named() -> None:
    cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=32, roll_deg=10, pitch_deg=35, cx=75.0)
    res = calibrate(perturb_field(pf.perspective_field(cam), 5, sigma_px=3.0))
    weak = [w for w in res.warnings if w.startswith("weakly determined")]
    assert weak
    assert "roll ±" in weak[0]
    assert "cx ±" in weak[0]
    assert res.condition_number > 1e3
    np.testing.assert_allclose(np.diagonal(res.correlation), 1.0)
    k = res.parameter_names.index("cx")
    assert abs(res.correlation[0, k]) > 0.9  # roll and cx trade off


def test_exact_fit_has_no_warnings() -> None:
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=70, roll_deg=5, pitch_deg=10, cx=30.0)
    res = calibrate(pf.perspective_field(cam))
    assert res.warnings == ()
    assert res.message.startswith("converged")


def test_insignificant_own_parameter() -> None:
    """A unified fit of a pinhole's field: ξ is not distinguishable from 0 (issue 13)."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=60, roll_deg=5, pitch_deg=10, cx=45.0)
    res = calibrate(perturb_field(pf.perspective_field(cam), 2, sigma_px=2.0), model="unified")
    assert any(w.startswith("xi = ") and "not significant" in w for w in res.warnings)
    fish = pf.UnifiedSpherical.from_fov(96, 72, math.radians(140), xi=0.9, roll=0.1, pitch=0.2)
    res = calibrate(perturb_field(pf.perspective_field(fish), 2, sigma_px=2.0), model="unified")
    assert not any("not significant" in w for w in res.warnings), res.warnings


@pytest.mark.slow
def test_insignificant_distortion_is_reported() -> None:
    """Issue 13: a lens model's distortion fitted to a noisy field without distortion is
    within 2 standard errors of 0, and ``message`` says so; a real distortion is not.
    (The check is the same for every model's own parameters; the division model is the
    cheapest lens model to fit.)"""
    pose = {"roll": 0.1, "pitch": -0.2, "cx": 42.0}
    for k1, quiet in ((0.0, False), (-0.2, True)):
        cam = pf.Division.from_fov(80, 60, 1.4, k1=k1, **pose)
        noisy = perturb_field(pf.perspective_field(cam), 1, sigma_px=4.0)
        res = calibrate(noisy, model="division", estimate=("k1",))
        assert res.success, res.message
        assert abs(res.camera.k1 - k1) < 3 * res.stderr["k1"]
        flagged = [w for w in res.warnings if w.startswith("k1 = ") and "not significant" in w]
        assert not flagged if quiet else flagged, res.warnings
        assert quiet or flagged[0] in res.message


@pytest.mark.parametrize("xi", [0.3, 0.9])
def test_a_fisheye_fitted_as_a_pinhole_is_flagged(xi: float) -> None:
    """Issue 17's model check: the pinhole fit of a unified field says so, names the model."""
    fish = pf.UnifiedSpherical.from_fov(96, 72, math.radians(110), xi=xi, roll=0.1, pitch=0.2)
    res = calibrate(perturb_field(pf.perspective_field(fish), 2, sigma_px=2.0))
    flagged = [w for w in res.warnings if "is not a pinhole camera's" in w]
    assert flagged
    assert "try model='unified'" in flagged[0]
    assert "try model='unified'" in res.message
    quiet = calibrate(perturb_field(pf.perspective_field(fish), 2, sigma_px=2.0), check_model=False)
    assert not any("not a pinhole" in w for w in quiet.warnings)


@pytest.mark.slow
def test_a_pincushion_lens_fitted_as_a_pinhole_is_flagged() -> None:
    """The model check reaches beyond the unified model (whose ξ ≥ 0 bends only one way):
    a Brown–Conrady pincushion field (k1 > 0) fitted as a pinhole gets one warning naming a
    model that fits it (the division model's k1 may be positive)."""
    cam = pf.BrownConrady.from_fov(96, 72, 1.2, k1=0.15, roll=0.1, pitch=-0.2)
    res = calibrate(perturb_field(pf.perspective_field(cam), 3, sigma_px=2.0))
    flagged = [w for w in res.warnings if "is not a pinhole camera's" in w]
    assert len(flagged) == 1, res.warnings
    assert "try model='division'" in flagged[0]
    assert "k1 = 0." in flagged[0]  # a positive k1


@pytest.mark.parametrize("seed", range(4))
def test_a_pinhole_field_is_not_flagged(seed: int) -> None:
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=80, roll_deg=-10, pitch_deg=15, cx=40.0)
    res = calibrate(perturb_field(pf.perspective_field(cam), seed, sigma_px=3.0))
    assert not any("not a pinhole" in w for w in res.warnings), res.warnings


def test_the_model_check_reads_the_registry(division: str) -> None:
    """A model defined in this file, with the pinhole as its special case, is checked too
    (the generic plugin: finite differences of its own fields) and fitted on its own."""
    cam = Division.from_fov(96, 72, math.radians(90), k=-0.25, roll=0.1, pitch=0.15, cx=44.0)
    field = pf.perspective_field(cam)
    fitted = calibrate(field, model=division)
    assert fitted.success, fitted.message
    assert abs(fitted.camera.k - cam.k) < 1e-6
    res = calibrate(perturb_field(field, 1, sigma_px=2.0))
    flagged = [w for w in res.warnings if "is not a pinhole camera's" in w]
    assert len(flagged) == 1, res.warnings
    assert "try model=" in flagged[0]
    assert division in flagged[0]  # suggested, or flagged by the score test
