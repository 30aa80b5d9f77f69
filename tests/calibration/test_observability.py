"""What a field cannot determine, said so (issue 25, item 3).

The equirectangular ``cx`` is an exact gauge (two cameras, one field) and ``regauge`` moves
a fit to a known ``cx``; ``unseparated`` names the parameters of an undetermined direction
(checked on Hessians whose null space is known, and on fits: up vectors alone, an EUCM at
its pinhole case); the declared priors of the prism models are added, overridden by the
call's, and absent when the parameter is not estimated; the default estimate sets hold a
real lens's terms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.calibration.equirectangular import regauge
from pfields.calibration.priors import check_priors
from pfields.calibration.problem import Problem
from pfields.calibration.uncertainty import unseparated
from pfields.cameras import MODELS, IntrinsicCamera
from pfields.errors import InvalidInputError, InvalidTypeError

PANO = pf.Equirectangular(320, 240, 60.0, 60.0, 161.0, 120.0, roll=0.2, pitch=0.3)


def fields_agree(a: pf.Camera, b: pf.Camera) -> float:
    """The largest difference of two cameras' fields (up and latitude; same validity)."""
    fa, fb = pf.perspective_field(a), pf.perspective_field(b)
    assert (fa.valid == fb.valid).all()
    m = fa.valid
    return float(max(np.abs(fa.up - fb.up)[m].max(), np.abs(fa.latitude - fb.latitude)[m].max()))


@pytest.mark.parametrize("cx", [100.0, 160.0, 161.0, 250.0])
@pytest.mark.parametrize(("roll", "pitch"), [(0.2, 0.3), (-1.0, 0.05), (2.5, -1.2), (0.0, 0.0)])
def test_the_equirectangular_cx_is_an_exact_gauge(cx: float, roll: float, pitch: float) -> None:
    """At every roll and pitch, the camera moved to another ``cx`` has the same field."""
    cam = pf.Equirectangular(320, 240, 60.0, 60.0, 161.0, 120.0, roll=roll, pitch=pitch)
    moved = regauge(cam, cx)
    assert moved.cx == cx
    assert moved.fx == cam.fx
    assert moved.cy == cam.cy
    assert fields_agree(cam, moved) < 1e-12
    back = regauge(moved, 161.0)
    assert abs(math.remainder(back.roll - roll, 2 * math.pi)) < 1e-12
    assert abs(back.pitch - pitch) < 1e-12


def test_a_known_cx_comes_back_exact() -> None:
    """``cx = 161`` at ``W = 320``: the fit holds ``W/2``; through ``regauge`` or with
    ``initial`` holding 161 the camera comes back to rounding."""
    field = pf.perspective_field(PANO)
    res = calibrate(field, model="equirectangular")
    assert res.success
    assert isinstance(res.camera, pf.Equirectangular)
    assert res.camera.cx == 160.0
    assert "cx" not in res.parameter_names
    held = calibrate(
        field,
        model="equirectangular",
        initial=pf.Equirectangular(320, 240, 50.0, 50.0, 161.0, 110.0),
    ).camera
    assert isinstance(held, pf.Equirectangular)
    for cam in (regauge(res.camera, 161.0), held):
        assert abs(cam.roll - PANO.roll) < 1e-9
        assert abs(cam.pitch - PANO.pitch) < 1e-9
        assert abs(cam.fx / PANO.fx - 1) < 1e-9
        assert abs(cam.cy - PANO.cy) < 1e-6
        assert cam.cx == 161.0


def test_regauge_refuses_other_cameras_and_bad_cx() -> None:
    with pytest.raises(InvalidTypeError, match="Equirectangular"):
        regauge(pf.Pinhole.from_fov(32, 24, 1.0), 16.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="cx"):
        regauge(PANO, math.inf)


def test_unseparated_names_the_null_space_of_a_known_hessian() -> None:
    """``H = AᵀA`` with column 3 = 2 · column 1 (in any units): the direction
    ``(0, 2, 0, −1)/√5`` in unit-diagonal coordinates is null — parameters b and d — and a
    zero column (e) is named too; a full-rank ``H`` names none."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 5))
    a[:, 3] = 2e3 * a[:, 1]  # d = 2000 b: other units, the same direction
    a[:, 4] = 0.0
    names = ("a", "b", "c", "d", "e")
    assert unseparated(a.T @ a, names) == ("b", "d", "e")
    full = rng.normal(size=(50, 4))
    assert unseparated(full.T @ full, names[:4]) == ()
    # nearly, but not, singular: a relative difference of 5e-5 between the columns gives
    # an eigenvalue ratio of ~3e-9, above 1e-10
    a[:, 3] = 2e3 * a[:, 1] + 1e-1 * rng.normal(size=50)
    assert unseparated(a[:, :4].T @ a[:, :4], names[:4]) == ()


def test_a_fit_says_what_it_cannot_separate() -> None:
    """Up vectors alone fix only the vertical vanishing point: the result names the
    parameters, warns, fails; priors on focal and principal point separate them."""
    cam = pf.Pinhole.from_degrees(160, 120, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    field = perturb_field(pf.perspective_field(cam), 3)
    res = calibrate(field, up_weight=1.0)
    assert not res.success
    assert res.unseparated == ("roll", "pitch", "log_focal", "cx", "cy")
    assert any(w.startswith("the field does not separate roll, pitch") for w in res.warnings)
    assert res.as_dict()["unseparated"] == list(res.unseparated)
    priors = {"focal": (104.0, 10.0), "cx": (80.0, 8.0), "cy": (60.0, 8.0)}
    separated = calibrate(field, up_weight=1.0, priors=priors)
    assert separated.success
    assert separated.unseparated == ()
    assert calibrate(field).unseparated == ()


def test_an_eucm_at_its_pinhole_case_cannot_tell_beta() -> None:
    """At ``α = 0`` the EUCM is the pinhole whatever ``β``: only ``β`` is named."""
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    res = calibrate(pf.perspective_field(cam), model="eucm")
    assert isinstance(res.camera, pf.EnhancedUnified)
    assert abs(res.camera.alpha) < 1e-9
    assert res.unseparated == ("beta",)
    assert not res.success
    assert any("does not separate beta" in w for w in res.warnings)


def problem(model: str, own: tuple[str, ...]) -> Problem:
    cls = MODELS[model]
    assert issubclass(cls, IntrinsicCamera)
    return Problem(cls, 64, 48, False, True, True, 32.0, 24.0, own=own)


def test_declared_priors_are_added_unless_the_call_names_them() -> None:
    own = ("k1", "k2", "p1", "p2", "s1", "s3")
    prism = problem("thin_prism_fisheye", own)
    terms = {t.name: (t.mean, t.sigma) for t in check_priors(None, prism)}
    assert terms == {"k2": (0.0, 0.02)} | dict.fromkeys(("p1", "p2", "s1", "s3"), (0.0, 0.001))
    terms = {t.name: (t.mean, t.sigma) for t in check_priors({"s1": (1e-4, 5e-3)}, prism)}
    assert terms["s1"] == (1e-4, 5e-3)
    assert terms["p1"] == (0.0, 1e-3)
    # a held parameter has no prior; a model without declared priors gets none
    assert [t.name for t in check_priors(None, problem("thin_prism_fisheye", ("k1", "p1")))] == [
        "p1"
    ]
    assert check_priors(None, problem("brown_conrady", ("k1", "k2", "p1", "p2"))) == ()


def test_the_default_sets_hold_a_real_lens_terms() -> None:
    def default(model: str) -> tuple[str, ...]:
        return tuple(p.name for p in MODELS[model].parameters if p.estimated)

    assert default("brown_conrady") == ("k1", "k2", "p1", "p2")
    assert default("kannala_brandt") == ("k1",)
    for model in ("thin_prism_fisheye", "rad_tan_thin_prism_fisheye"):
        assert default(model) == ("k1", "k2", "p1", "p2", "s1", "s3")
        declared = {p.name: p.prior for p in MODELS[model].parameters if p.prior is not None}
        assert declared == {"k2": 0.02} | dict.fromkeys(("p1", "p2", "s1", "s3"), 1e-3)


def test_a_pixel_at_the_edge_of_the_fold_has_no_derivative() -> None:
    """A sample just inside the image of a Brown–Conrady fold (``k1 < 0``): a difference's
    step of the focal hides it, and the jump to the constant unseen residual was a
    derivative of ~π/2h ≈ 1e6 that swamped ``H`` (a fit ended "singular" so). The implicit
    Jacobian (``calibration.implicit``) differentiates the ray itself, so no row holds that
    jump: every entry is finite and the interior sample's rows are ordinary derivatives.
    """
    from pfields.calibration.base import ModelCalibration
    from pfields.calibration.problem import Samples

    k1 = -0.18
    cam = pf.BrownConrady(160, 120, 100.0, 100.0, 80.0, 60.0, k1=k1, roll=0.1, pitch=0.2)
    fold = 1 / math.sqrt(-3 * k1)
    edge = cam.fx * fold * (1 + k1 * fold**2)  # the fold's image radius, pixels
    xy = np.array([[80.0 + edge * (1 - 1e-9), 60.0], [70.0, 50.0]])
    field = pf.perspective_at(cam, xy)
    assert field.valid.all()
    one = np.ones(2)
    samples = Samples(xy, field.up.astype(float), field.latitude.astype(float), one, one, one)
    fixed = {p.name: p.default for p in pf.BrownConrady.parameters if p.name != "k1"}
    prob = Problem(pf.BrownConrady, 160, 120, False, True, True, 80.0, 60.0, ("k1",), fixed)
    theta = prob.pack_camera(cam)
    _, jac = ModelCalibration().residuals(prob, samples, theta, jacobian=True)
    assert jac is not None
    assert np.isfinite(jac).all()
    assert np.abs(jac[[1, 3]]).max() < 1e3  # the interior sample's up and latitude rows
    assert np.abs(jac[[0, 2]]).max() < 1e5  # steep near the fold, but no jump of ~π/2h = 1.6e6
