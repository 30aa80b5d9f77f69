"""The generic route's implicit Jacobian, the zoo's clean round trips, and bounded work (issue 25).

Jacobians: against central differences of the residuals computed from the camera's own
field (``generic_residuals``, through ``perspective_at``: an independent route), Richardson-
extrapolated (steps ``h`` and ``h/2``, error ``O(h⁴)``), with each column's step sized to its
rate so that the reference stays in the linear range; agreement to 1e-6 of each column's
largest entry (the implicit columns err by ~1e-9 here, the reference by less).

Round trips: clean 160×120 fields of every model, every nonzero parameter estimated, come back
to roll and pitch within 1e-5°, focal and principal point within 1e-6 relative, own parameters
within 1e-6 — the issue's bound.

The closed forms of the route, each against an independent route:
``Distortion.coefficient_jacobian`` against central differences of ``Distortion.distort`` in
each coefficient (zero ones too; error ~1e-10, tolerance 1e-7 of each column's largest
entry); the own parameters' columns from it against differences of the projection (the
central models' route); ``implicit_vfov_gradient`` against central differences of
``centered_vfov`` of moved cameras; the vfov grid of the generic starts against one camera
per grid value.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibratable_models, calibrate, implicit
from pfields.calibration.base import ModelCalibration, finite_difference_jacobian
from pfields.calibration.edge_rays import implicit_vfov_gradient
from pfields.calibration.fit import LARGE_RESIDUAL, residual_warning
from pfields.calibration.generic import _vfov_grid
from pfields.calibration.implicit import (
    _along,
    _coefficient_columns,
    _distortion_slot,
    _OwnParameter,
    implicit_residuals,
)
from pfields.calibration.initial import GRID_SAMPLES, TRUNCATE, VFOV_GRID, angles, thin
from pfields.calibration.problem import Problem, Samples, generic_residuals
from pfields.calibration.warm import seed_warm
from pfields.cameras import centered_vfov

from .conftest import setup_of

W, H = 160, 120
POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 83.0, "cy": 56.5}

#: A camera of each calibratable model with every own parameter nonzero (COLMAP's names).
#: The thin-prism fisheyes' coefficients (as benchmarks/calibrate.py's zoo).
_KB = {"k1": 0.04, "k2": -0.01, "k3": 0.002, "k4": -5e-4}
_TANGENTIAL = {"p1": 1e-3, "p2": -8e-4}
_PRISM = {"s1": 5e-4, "s2": -3e-4, "s3": 4e-4, "s4": 2e-4}
_RAD_TAN = {**_KB, "k5": 1e-4, "k6": -2e-5, **_TANGENTIAL, **_PRISM}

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
        pf.ThinPrismFisheye.from_fov(W, H, 2.4, **_KB, **_TANGENTIAL, **_PRISM, **POSE),
        (*_KB, *_TANGENTIAL, *_PRISM),
    ),
    "RAD_TAN_THIN_PRISM_FISHEYE": (
        pf.RadTanThinPrismFisheye.from_fov(W, H, 2.4, **_RAD_TAN, **POSE),
        tuple(_RAD_TAN),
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


# -- the closed forms ------------------------------------------------------------------------

Distortion = type(ZOO["FULL_OPENCV"][0]._terms)

MAPS = {
    "full": Distortion(
        (-0.2, 0.04, 0.01), (0.05, -0.01, 0.005), 1e-3, -8e-4, (5e-4, -3e-4, 4e-4, 2e-4)
    ),
    "fisheye": Distortion((0.04, -0.01, 0.002, -5e-4)),
    "prism": Distortion((0.04, -0.01), (), 1e-3, -8e-4, (5e-4, -3e-4, 4e-4, 2e-4)),
    "after radial": Distortion(
        (0.04, -0.01, 0.002, -5e-4, 1e-4, -2e-5),
        (),
        1e-3,
        -8e-4,
        (5e-4, -3e-4, 4e-4, 2e-4),
        after_radial=True,
    ),
    "after radial, rational": Distortion(
        (-0.1, 0.02), (0.03,), 2e-3, 1e-3, (1e-3, 0.0, -5e-4, 0.0), after_radial=True
    ),
}
SLOTS = ("a1", "a2", "a3", "a4", "a5", "a6", "b1", "b2", "b3", "p1", "p2", "s1", "s2", "s3", "s4")


def moved(d, slot, h):
    """The map with coefficient ``slot`` moved by ``h`` (a missing one from 0)."""
    kind, i = slot[0], int(slot[1:])
    if kind in "ab":
        name = "numerator" if kind == "a" else "denominator"
        c = list(getattr(d, name))
        c += [0.0] * (i - len(c))
        c[i - 1] += h
        return dataclasses.replace(d, **{name: tuple(c)})
    if slot in ("p1", "p2"):
        return dataclasses.replace(d, **{slot: getattr(d, slot) + h})
    s = list(d.s)
    s[i - 1] += h
    return dataclasses.replace(d, s=tuple(s))


@pytest.mark.parametrize("name", list(MAPS))
def test_coefficient_jacobian_matches_central_differences(name):
    d = MAPS[name]
    rng = np.random.default_rng(len(name))
    x, y = rng.uniform(-0.8, 0.8, (2, 64))
    dx, dy = rng.normal(size=(2, 64))
    got = d.coefficient_jacobian(x, y, dx, dy, SLOTS)
    assert set(got) == set(SLOTS)

    def value(m):
        xd, yd, j11, j12, j21, j22 = m.distort(x, y, jacobian=True)
        return np.array([xd, yd, j11 * dx + j12 * dy, j21 * dx + j22 * dy])

    h = 1e-6
    for slot in SLOTS:
        ref = (value(moved(d, slot, h)) - value(moved(d, slot, -h))) / (2 * h)
        error = np.abs(np.array(got[slot]) - ref).max(axis=1)
        assert (error <= 1e-7 * np.abs(ref).max(axis=1) + 1e-12).all(), (slot, error)


def test_coefficient_jacobian_refuses_unknown_slots():
    with pytest.raises(KeyError, match="k1"):
        MAPS["full"].coefficient_jacobian(np.zeros(1), np.zeros(1), np.ones(1), np.ones(1), ("k1",))


LENSES = ["FULL_OPENCV", "OPENCV_FISHEYE", "THIN_PRISM_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE"]


def slot_values(d):
    """The coefficients of a map by slot (trailing zeros of the radial factor included)."""
    out = {f"a{i}": 0.0 for i in range(1, 9)} | {f"b{i}": 0.0 for i in range(1, 9)}
    out |= {f"a{i}": c for i, c in enumerate(d.numerator, start=1)}
    out |= {f"b{i}": c for i, c in enumerate(d.denominator, start=1)}
    return out | {"p1": d.p1, "p2": d.p2} | {f"s{i}": c for i, c in enumerate(d.s, start=1)}


@pytest.mark.parametrize("name", LENSES)
def test_every_lens_parameter_is_one_coefficient_of_its_map(name):
    cam, _ = ZOO[name]
    for p in cam.parameters:
        slot = _distortion_slot(cam, p.name)
        # moving the parameter moves that coefficient alone, by as much
        before = slot_values(cam._terms)
        after = slot_values(cam.replace(**{p.name: getattr(cam, p.name) + 0.25})._terms)
        changed = {k for k in before if after[k] != before[k]}
        assert changed == {slot}, (p.name, slot, changed)
        assert after[slot] - before[slot] == pytest.approx(0.25)
    assert _distortion_slot(ZOO["DOUBLE_SPHERE"][0], "xi") is None


@pytest.mark.parametrize("name", LENSES)
def test_closed_form_columns_equal_the_projection_differences(name):
    cam, _ = ZOO[name]
    names = tuple(p.name for p in cam.parameters)  # every parameter, the zero ones too
    problem = problem_of(cam, names, False)
    theta = problem.pack_camera(cam)
    rng = np.random.default_rng(5)
    xy = rng.uniform(0, 1, (80, 2)) * [cam.width, cam.height]
    rx, ry, rz, valid = cam._unproject_c(xy[:, 0], xy[:, 1])
    s = (rx[valid], ry[valid], rz[valid])
    a = tuple(float(c) for c in cam.up_direction)
    n = s[0] * a[0] + s[1] * a[1] + s[2] * a[2]
    t = tuple((a[k] - n * s[k]) for k in range(3))
    norm = np.sqrt(sum(c * c for c in t))
    t = tuple(c / norm for c in t)
    closed = _coefficient_columns(cam, names, s, t)
    assert closed is not None
    low, high = problem.bounds()
    x, y = xy[valid, 0], xy[valid, 1]
    up = _along(cam, x, y, s, t)
    for k, (gx, gy, hx, hy) in enumerate(closed, start=problem.own_start):
        own = _OwnParameter(problem, cam, theta, k, (float(low[k]), float(high[k])))
        rgx, rgy = own.projection_derivative(s)
        rhx, rhy = own.up_derivative(x, y, s, t, up)
        for got, ref in ((cam.fx * gx, rgx), (cam.fy * gy, rgy), (cam.fx * hx, rhx)):
            assert np.abs(got - ref).max() <= 1e-6 * np.abs(ref).max() + 1e-9, problem.names[k]
        assert np.abs(cam.fy * hy - rhy).max() <= 1e-6 * np.abs(rhy).max() + 1e-9


@pytest.mark.parametrize("name", list(ZOO))
@pytest.mark.parametrize("separate", [False, True])
def test_implicit_vfov_gradient_matches_differences_of_the_centred_vfov(name, separate):
    cam, estimate = ZOO[name]
    problem = problem_of(cam, estimated(cam, estimate), separate)
    theta = problem.pack_camera(cam)
    got = implicit_vfov_gradient(problem, theta)
    assert got is not None
    low, high = problem.bounds()
    moving = np.array(
        [n.startswith("log_") or k >= problem.own_start for k, n in enumerate(problem.names)]
    )

    def vfov(t):
        full = theta.copy()
        full[moving] = t
        return np.array([centered_vfov(problem.camera(full))])

    ref = np.zeros(problem.size)
    ref[moving] = finite_difference_jacobian(vfov, theta[moving], low[moving], high[moving])[0]
    assert np.abs(got - ref).max() <= 1e-6 * np.abs(ref).max()
    assert ModelCalibration().vfov_gradient(problem, theta) == pytest.approx(got)


def test_implicit_vfov_gradient_declines_an_undefined_ray():
    # a fisheye whose image circle misses the top and bottom edges: no vfov, no gradient
    cam = pf.KannalaBrandt(160, 120, 10.0, 10.0, 80.0, 60.0, k1=0.01)
    assert math.isnan(centered_vfov(cam))
    problem = problem_of(cam, ("k1",), False)
    assert implicit_vfov_gradient(problem, problem.pack_camera(cam)) is None


def reference_grid(problem, samples):
    """The grid of fields of view one camera per value (the route the unit camera replaces)."""
    idx = thin(samples, GRID_SAMPLES)
    xy, lat, w = samples.xy[idx], samples.latitude[idx], samples.weight[idx]
    own = {n: problem.parameter(n).start_values[0] for n in problem.own}
    parameters = {**problem.fixed, **own}
    scored = []
    for vfov in VFOV_GRID[problem.model.max_vfov(parameters) > VFOV_GRID]:
        try:
            f = problem.model._focal_for_vfov(problem.height, float(vfov), parameters)
            camera = problem.model(
                problem.width, problem.height, f, f, problem.cx, problem.cy, **parameters
            )
        except pf.InvalidInputError:
            continue
        with np.errstate(all="ignore"):
            r, valid = camera._unproject(xy)
        valid &= np.isfinite(r).all(axis=1)
        rv, wv = r[valid], w[valid]
        a = np.linalg.solve((rv * wv[:, None]).T @ rv, (rv * wv[:, None]).T @ np.sin(lat[valid]))
        a /= np.linalg.norm(a)
        error = np.abs(np.arcsin(np.clip(rv @ a, -1, 1)) - lat[valid])
        roll, pitch = angles(a)
        theta = problem.pack(roll, pitch, f, f, problem.cx, problem.cy, **own)
        scored.append((float(np.minimum(error, TRUNCATE).mean()), theta))
    scored.sort(key=lambda item: item[0])
    return [theta for _, theta in scored[:3]]


@pytest.mark.parametrize("name", ["EUCM", "DOUBLE_SPHERE", "OPENCV", "THIN_PRISM_FISHEYE"])
def test_the_vfov_grid_equals_one_camera_per_value(name):
    cam, estimate = ZOO[name]
    setup = setup_of(pf.perspective_field(cam), cam.model, estimate=estimate, loss_scale=0.05)
    got = _vfov_grid(setup.problem, setup.samples)
    ref = reference_grid(setup.problem, setup.samples)
    assert len(got) == len(ref) == 3
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


# -- the warm starts and the start ranking ------------------------------------------------


def zoo_setup(name, field=None):
    cam, estimate = ZOO[name]
    return setup_of(
        pf.perspective_field(cam) if field is None else field,
        cam.model,
        estimate=estimate,
        loss_scale=0.05,
        max_pixels=None,
    )


@pytest.mark.parametrize(
    "name", ["FULL_OPENCV", "THIN_PRISM_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE"]
)
def test_seeded_and_ranked_residuals_equal_the_models_own_route(name):
    # a camera beside the truth: nonzero residuals, every pixel seen
    cam, _ = ZOO[name]
    setup = zoo_setup(name)
    assert setup.start is not None
    problem, fine, coarse = setup.problem, setup.samples, setup.start
    theta = problem.pack_camera(cam.replace(fx=cam.fx * 1.01, fy=cam.fy * 1.01, roll=0.15))
    cold, _ = implicit_residuals(problem, dataclasses.replace(fine, warm={}), theta)
    # ranking a start: Newton from the undistorted guess, no rays kept
    ranked = setup.plugin.start_residuals(problem, fine, theta)
    np.testing.assert_allclose(ranked, cold, rtol=0, atol=1e-12)
    assert problem.model not in fine.warm
    # the fine grid's first evaluation from the coarse grid's rays (seed_warm)
    implicit_residuals(problem, coarse, theta, jacobian=True)
    seed_warm(coarse, fine, problem.model)
    assert problem.model in fine.warm
    seeded, jac = implicit_residuals(problem, fine, theta, jacobian=True)
    np.testing.assert_allclose(seeded, cold, rtol=0, atol=1e-12)
    _, ref = implicit_residuals(problem, dataclasses.replace(fine, warm={}), theta, jacobian=True)
    np.testing.assert_allclose(jac, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # kept residuals: the same vector again, not the array handed out
    again, _ = implicit_residuals(problem, fine, theta)
    again[:] = 0.0
    np.testing.assert_allclose(implicit_residuals(problem, fine, theta)[0], cold, atol=1e-12)


@pytest.mark.parametrize("name", ["OPENCV", "DOUBLE_SPHERE"])
def test_a_wider_problem_at_the_same_camera_reuses_the_kept_rays_exactly(name):
    # the held columns at a solution (held.held_columns): the problem with more of the
    # model's parameters estimated, at the camera of the last evaluation, finds its state
    cam, _ = ZOO[name]
    setup = zoo_setup(name)
    narrow, fine = setup.problem, setup.samples
    names = [p.name for p in cam.parameters]
    narrow = dataclasses.replace(
        narrow, own=tuple(names[:1]), fixed={n: float(getattr(cam, n)) for n in names[1:]}
    )
    wide = dataclasses.replace(narrow, own=tuple(names), fixed={})
    near = cam.replace(fx=cam.fx * 1.01, fy=cam.fy * 1.01, roll=0.15)
    theta = narrow.pack_camera(near)
    theta_wide = wide.pack_camera(near)
    r, jac = implicit_residuals(narrow, fine, theta, jacobian=True)
    kept = fine.warm[implicit._STATE]
    assert implicit._state_key(wide, wide.raw(theta_wide)) in kept  # the same camera
    r_wide, jac_wide = implicit_residuals(wide, fine, theta_wide, jacobian=True)
    cold, ref = implicit_residuals(
        wide, dataclasses.replace(fine, warm={}), theta_wide, jacobian=True
    )
    np.testing.assert_array_equal(r_wide, r)
    np.testing.assert_allclose(r_wide, cold, rtol=0, atol=1e-12)
    np.testing.assert_allclose(jac_wide, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    index = [wide.names.index(n) for n in narrow.names]
    np.testing.assert_allclose(jac_wide[:, index], jac, rtol=0, atol=1e-12 * np.abs(jac).max())
    # a few states are kept, the oldest dropped
    for k in range(implicit.STATES + 2):
        implicit_residuals(narrow, fine, theta + 1e-3 * (k + 1), jacobian=True)
    assert len(fine.warm[implicit._STATE]) == implicit.STATES


def test_seed_warm_needs_every_coarse_ray():
    setup = zoo_setup("OPENCV")
    problem, fine, coarse = setup.problem, setup.samples, setup.start
    s = tuple(np.ones(coarse.count) * c for c in (0.0, 0.0, 1.0))
    valid = np.ones(coarse.count, dtype=bool)
    valid[0] = False
    coarse.warm[problem.model] = (s, valid)
    seed_warm(coarse, fine, problem.model)
    assert problem.model not in fine.warm
