"""The generic route's implicit Jacobian, the zoo's clean round trips, and bounded work (issue 25).

Jacobians: against central differences of the residuals computed from the camera's own
field (``generic_residuals``, through ``perspective_at``: an independent route), Richardson-
extrapolated (steps ``h`` and ``h/2``, error ``O(h⁴)``), with each column's step sized to its
rate so that the reference stays in the linear range; agreement to 1e-6 of each column's
largest entry (the implicit columns err by ~1e-9 here, the reference by less).

Round trips: clean 160×120 fields of every model, every nonzero parameter estimated, come back
to roll and pitch within 1e-5°, focal and principal point within 1e-6 relative, own parameters
within 1e-6 — the issue's bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibratable_models, calibrate
from pfields.calibration.fit import LARGE_RESIDUAL, residual_warning
from pfields.calibration.implicit import implicit_residuals
from pfields.calibration.problem import Problem, Samples, generic_residuals

W, H = 160, 120
POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 83.0, "cy": 56.5}

#: A camera of each calibratable model with every own parameter nonzero (COLMAP's names).
ZOO: dict[str, tuple[pf.Camera, tuple[str, ...] | None]] = {
    "PINHOLE": (pf.Pinhole.from_fov(W, H, 1.2, **POSE), None),
    "UNIFIED": (pf.UnifiedSpherical.from_fov(W, H, 2.0, xi=0.8, **POSE), None),
    "SIMPLE_RADIAL": (pf.BrownConrady.from_fov(W, H, 1.2, k1=-0.18, **POSE), ("k1",)),
    "RADIAL": (pf.BrownConrady.from_fov(W, H, 1.2, k1=-0.2, k2=0.04, **POSE), ("k1", "k2")),
    "OPENCV": (
        pf.BrownConrady.from_fov(W, H, 1.2, k1=-0.2, k2=0.04, p1=1e-3, p2=-8e-4, **POSE),
        ("k1", "k2", "p1", "p2"),
    ),
    "FULL_OPENCV": (
        pf.BrownConrady.from_fov(
            W,
            H,
            1.2,
            k1=-0.2,
            k2=0.04,
            p1=1e-3,
            p2=-8e-4,
            k3=0.01,
            k4=0.05,
            k5=-0.01,
            k6=0.005,
            **POSE,
        ),
        ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    ),
    "DIVISION": (pf.Division.from_fov(W, H, 1.6, k1=-0.25, **POSE), None),
    "EUCM": (pf.EnhancedUnified.from_fov(W, H, 2.4, alpha=0.6, beta=1.15, **POSE), None),
    "FOV": (pf.FieldOfView.from_fov(W, H, 2.2, omega=0.85, **POSE), None),
    "DOUBLE_SPHERE": (pf.DoubleSphere.from_fov(W, H, 2.4, xi=-0.2, alpha=0.58, **POSE), None),
    "OPENCV_FISHEYE": (
        pf.KannalaBrandt.from_fov(W, H, 2.4, k1=0.04, k2=-0.01, k3=0.002, k4=-5e-4, **POSE),
        ("k1", "k2", "k3", "k4"),
    ),
    "THIN_PRISM_FISHEYE": (
        pf.ThinPrismFisheye.from_fov(
            W,
            H,
            2.4,
            k1=0.04,
            k2=-0.01,
            k3=0.002,
            k4=-5e-4,
            p1=1e-3,
            p2=-8e-4,
            s1=5e-4,
            s2=-3e-4,
            s3=4e-4,
            s4=2e-4,
            **POSE,
        ),
        ("k1", "k2", "k3", "k4", "p1", "p2", "s1", "s2", "s3", "s4"),
    ),
    "RAD_TAN_THIN_PRISM_FISHEYE": (
        pf.RadTanThinPrismFisheye.from_fov(
            W,
            H,
            2.4,
            k1=0.04,
            k2=-0.01,
            k3=0.002,
            k4=-5e-4,
            k5=1e-4,
            k6=-2e-5,
            p1=1e-3,
            p2=-8e-4,
            s1=5e-4,
            s2=-3e-4,
            s3=4e-4,
            s4=2e-4,
            **POSE,
        ),
        ("k1", "k2", "k3", "k4", "k5", "k6", "p1", "p2", "s1", "s2", "s3", "s4"),
    ),
    "EQUIRECTANGULAR": (pf.Equirectangular(W, H, 40.0, 40.0, 80.0, 56.5, 0.1, -0.2), None),
}


def estimated(cam: pf.Camera, estimate: tuple[str, ...] | None) -> tuple[str, ...]:
    return tuple(
        p.name
        for p in cam.parameters
        if (p.name in estimate if estimate is not None else p.estimated)
    )


def problem_of(cam, own, separate):
    fixed = {p.name: float(getattr(cam, p.name)) for p in cam.parameters if p.name not in own}
    free_cx = "cx" not in cam.gauge_parameters
    return Problem(
        type(cam),
        cam.width,
        cam.height,
        separate,
        free_cx,
        True,
        cam.cx,
        cam.cy,
        own=own,
        fixed=fixed,
    )


def samples_of(cam, rng, count=150):
    """Observations of a nearby camera at random pixels (nonzero residuals)."""
    xy = rng.uniform(0, 1, (count, 2)) * [cam.width, cam.height]
    other = cam.replace(roll=cam.roll + 0.03, fx=cam.fx * 1.03, fy=cam.fy * 1.03)
    obs = pf.perspective_at(other, xy)
    ok = obs.valid & pf.perspective_at(cam, xy).valid
    w = rng.uniform(0.5, 2.0, int(ok.sum()))
    return Samples(xy[ok], obs.up[ok], obs.latitude[ok], np.sqrt(w), np.sqrt(0.5 * w), w)


def reference_jacobian(problem, samples, theta, jac):
    """Richardson-extrapolated central differences of the field route's residuals."""
    out = np.empty_like(jac)
    for i in range(theta.shape[0]):
        rate = max(1.0, float(np.abs(jac[:, i]).max()))
        h = 1e-6 * min(max(1.0, abs(float(theta[i]))), 1.0 / rate)

        def column(step, i=i):
            plus, minus = theta.copy(), theta.copy()
            plus[i] += step
            minus[i] -= step
            r_plus = generic_residuals(problem, samples, plus)
            r_minus = generic_residuals(problem, samples, minus)
            return (r_plus - r_minus) / (2 * step)

        out[:, i] = (4 * column(h / 2) - column(h)) / 3
    return out


def test_the_zoo_covers_every_calibratable_model():
    assert {type(c).model for c, _ in ZOO.values()} == set(calibratable_models())


@pytest.mark.parametrize("name", list(ZOO))
@pytest.mark.parametrize("separate", [False, True])
def test_implicit_jacobian_matches_central_differences(name, separate):
    cam, estimate = ZOO[name]
    problem = problem_of(cam, estimated(cam, estimate), separate)
    samples = samples_of(cam, np.random.default_rng(len(name)))
    theta = problem.pack_camera(cam)
    with np.errstate(all="ignore"):
        values, jac = implicit_residuals(problem, samples, theta, jacobian=True)
        np.testing.assert_allclose(values, generic_residuals(problem, samples, theta), atol=1e-12)
        ref = reference_jacobian(problem, samples, theta, jac)
    scale = np.abs(ref).max(axis=0) + 1e-12
    error = np.abs(jac - ref).max(axis=0) / scale
    assert error.max() < 1e-6, dict(zip(problem.names, error, strict=True))


@pytest.mark.parametrize("name", ["FULL_OPENCV", "RAD_TAN_THIN_PRISM_FISHEYE", "DOUBLE_SPHERE"])
def test_implicit_jacobian_for_any_subset_and_at_a_bound(name):
    cam, estimate = ZOO[name]
    names = estimated(cam, estimate)
    rng = np.random.default_rng(7)
    for _ in range(3):
        own = tuple(n for n in names if rng.uniform() < 0.5)
        problem = problem_of(cam, own, bool(rng.integers(2)))
        samples = samples_of(cam, rng)
        theta = problem.pack_camera(cam)
        with np.errstate(all="ignore"):
            jac = implicit_residuals(problem, samples, theta, jacobian=True)[1]
            ref = reference_jacobian(problem, samples, theta, jac)
        scale = np.abs(ref).max(axis=0) + 1e-12
        assert (np.abs(jac - ref).max(axis=0) / scale).max() < 1e-6, own


def test_implicit_jacobian_one_sided_at_a_bound():
    # a double sphere at α = 0 (its lower bound): the one-sided second-order difference
    cam = pf.DoubleSphere.from_fov(W, H, 1.6, xi=0.3, alpha=0.0, **POSE)
    problem = problem_of(cam, ("xi", "alpha"), False)
    samples = samples_of(cam, np.random.default_rng(3))
    theta = problem.pack_camera(cam)
    with np.errstate(all="ignore"):
        jac = implicit_residuals(problem, samples, theta, jacobian=True)[1]
        h = 1e-6
        cols = []
        for step in (h, h / 2):
            moved = [theta.copy() for _ in range(2)]
            moved[0][-1] += step
            moved[1][-1] += 2 * step
            r0 = generic_residuals(problem, samples, theta)
            r1, r2 = (generic_residuals(problem, samples, t) for t in moved)
            cols.append((-3 * r0 + 4 * r1 - r2) / (2 * step))
        ref = (4 * cols[1] - cols[0]) / 3
    assert np.abs(jac[:, -1] - ref).max() < 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("name", list(ZOO))
def test_clean_fields_of_the_zoo_come_back_exactly(name):
    cam, estimate = ZOO[name]
    res = calibrate(pf.perspective_field(cam), model=cam.model, estimate=estimate)
    got = res.camera
    assert got is not None, res.message
    assert "did not converge" not in res.message
    assert abs(math.degrees(math.remainder(got.roll - cam.roll, 2 * math.pi))) < 1e-5
    assert abs(math.degrees(got.pitch - cam.pitch)) < 1e-5
    for axis, size in (("x", cam.width), ("y", cam.height)):
        assert getattr(got, f"f{axis}") == pytest.approx(getattr(cam, f"f{axis}"), rel=1e-6)
        if f"c{axis}" not in cam.gauge_parameters:
            assert abs(getattr(got, f"c{axis}") - getattr(cam, f"c{axis}")) < 1e-6 * size
    for p in estimated(cam, estimate):
        assert getattr(got, p) == pytest.approx(getattr(cam, p), abs=1e-6), p


def test_a_subset_of_the_parameters_comes_back_exactly():
    # the others at their defaults (where calibrate holds what it does not estimate)
    cam, _ = ZOO["FULL_OPENCV"]
    held = cam.replace(p1=0.0, k3=0.0, k4=0.0, k5=0.0, k6=0.0)
    res = calibrate(pf.perspective_field(held), model=cam.model, estimate=("p2", "k1", "k2"))
    assert res.parameter_names[-3:] == ("k1", "k2", "p2")
    got = res.camera
    for p in ("k1", "k2", "p2"):
        assert getattr(got, p) == pytest.approx(getattr(held, p), abs=1e-6), p
    assert got.fx == pytest.approx(held.fx, rel=1e-6)
    assert abs(math.degrees(got.pitch - held.pitch)) < 1e-5


# -- bounded work (issue 25, item 4) ---------------------------------------------------------


def test_double_sphere_on_a_pinhole_field_converges_to_the_special_case_fast():
    cam = pf.Pinhole.from_fov(W, H, 1.2, **POSE)
    res = calibrate(pf.perspective_field(cam), model="double_sphere")
    assert res.camera is not None
    assert abs(res.camera.xi) < 1e-7
    assert abs(res.camera.alpha) < 1e-7
    assert res.camera.fx == pytest.approx(cam.fx, rel=1e-6)
    assert res.nfev <= 30


def test_lens_model_on_a_constant_or_nearly_constant_field_ends_within_the_budget():
    constant = pf.PerspectiveField(
        np.tile([0.0, -1.0], (H, W, 1)), np.full((H, W), 0.3), np.ones((H, W), bool)
    )
    res = calibrate(constant, model="brown_conrady")
    assert not res.success
    assert "constant" in res.message
    narrow = pf.perspective_field(pf.Pinhole.from_fov(W, H, 1e-4, pitch=0.3))
    for budget in (5, 40):
        res = calibrate(narrow, model="brown_conrady", max_iterations=budget)
        assert res.nfev <= budget
        assert res.iterations <= budget


@pytest.mark.parametrize("name", ["OPENCV", "DOUBLE_SPHERE"])
def test_max_iterations_bounds_every_evaluation(name):
    cam, estimate = ZOO[name]
    noisy = pf.calibration.perturb_field(pf.perspective_field(cam), 1)
    for budget in (1, 4, 12):
        res = calibrate(noisy, model=cam.model, estimate=estimate, max_iterations=budget)
        assert res.nfev <= budget
        assert res.iterations <= budget


def test_a_pure_noise_field_is_reported_as_unexplained():
    rng = np.random.default_rng(0)
    up = rng.normal(size=(H, W, 2))
    up /= np.linalg.norm(up, axis=-1, keepdims=True)
    noise = pf.PerspectiveField(up, rng.uniform(-1.5, 1.5, (H, W)), np.ones((H, W), bool))
    res = calibrate(noise)
    assert any(w.startswith("the residuals are large") for w in res.warnings)
    assert "the residuals are large" in res.message
    clean = calibrate(pf.perspective_field(ZOO["PINHOLE"][0]))
    assert not any(w.startswith("the residuals are large") for w in clean.warnings)


def test_residual_warning_threshold():
    w = np.ones(4)
    samples = Samples(np.zeros((4, 2)), np.tile([0.0, -1.0], (4, 1)), np.zeros(4), w, w, w)
    small = np.full(8, 0.5 * LARGE_RESIDUAL)
    assert residual_warning(samples, small) is None
    large = np.concatenate([np.full(5, 2 * LARGE_RESIDUAL), np.zeros(3)])
    assert residual_warning(samples, large) is not None


@pytest.mark.parametrize(
    "turns", [(0.0, 2 * math.pi), (math.pi, math.pi), (-2 * math.pi, -2 * math.pi)]
)
def test_angles_the_solver_reaches_beyond_the_cameras_domain_give_the_same_residuals(turns):
    # θ is unbounded in roll and pitch (problem.py); the implicit route read the raw angles
    # into up_direction, which refuses a pitch beyond ±π/2 (a fuzz find: pitch 6.34).
    cam = pf.KannalaBrandt(W, H, 40.0, 40.0, 80.0, 56.5, k1=0.02, roll=0.1, pitch=0.3)
    prob = problem_of(cam, ("k1",), False)
    samples = samples_of(cam, np.random.default_rng(3))
    theta = prob.pack_camera(cam)
    value, _ = implicit_residuals(prob, samples, theta, jacobian=False)
    dr, dp = turns
    moved = theta.copy()
    # a(r + π, π − p) = a(r, p) and a(r, p + 2π) = a(r, p): the same up, the same camera
    if dr == math.pi:
        moved[0], moved[1] = theta[0] + math.pi, math.pi - theta[1]
    else:
        moved[0], moved[1] = theta[0] + dr, theta[1] + dp
    assert abs(moved[1]) > math.pi / 2
    value2, jac2 = implicit_residuals(prob, samples, moved, jacobian=True)
    np.testing.assert_allclose(value2, value, atol=1e-12)
    assert jac2 is not None
    assert np.isfinite(jac2).all()
