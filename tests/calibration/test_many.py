"""calibrate_many: exact on clean frames, the block solver and covariance against dense
linear algebra, sharing nothing equals calibrating each, and what sharing buys."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields import testing as pft
from pfields.calibration import calibrate, calibrate_many, perturb_field
from pfields.calibration.joint import BlockSystem
from pfields.cameras import centered_vfov


def frames(count: int, seed: int, size=(96, 72), vfov=60.0, cx=40.0, cy=38.0, **kwargs):
    rng = np.random.default_rng(seed)
    w, h = size
    return [
        pf.Pinhole.from_degrees(
            w,
            h,
            vfov_deg=vfov,
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-30, 30),
            cx=cx,
            cy=cy,
            **kwargs,
        )
        for _ in range(count)
    ]


def test_clean_frames_come_back_exactly() -> None:
    cams = frames(4, 0)
    res = calibrate_many([pf.perspective_field(c) for c in cams])
    assert res.success, res.message
    assert res.shared == ("focal", "cx", "cy")
    for est, cam in zip(res.cameras, cams, strict=True):
        pft.assert_cameras_close(est, cam, angle_atol=1e-9, pixel_atol=1e-7)
    assert res.shared_stderr["cx"] < 1e-8
    d = res.as_dict()
    assert d["shared"] == ["focal", "cx", "cy"]
    assert len(d["results"]) == 4


def test_sharing_nothing_is_calibrating_each() -> None:
    """``shared=()`` makes the problem separable: the same minima as one call per field."""
    cams = frames(3, 1)
    fields = [perturb_field(pf.perspective_field(c), i, sigma_px=2.0) for i, c in enumerate(cams)]
    joint = calibrate_many(fields, shared=())
    assert joint.success, joint.message
    for field, est, result in zip(fields, joint.cameras, joint.results, strict=True):
        single = calibrate(field)
        pft.assert_cameras_close(est, single.camera, angle_atol=1e-6, pixel_atol=1e-4)
        for name in ("roll", "cx"):
            assert result.stderr[name] == pytest.approx(single.stderr[name], rel=1e-3)


def block_arrow(rng: np.random.Generator, n: int, s: int, ell: int) -> tuple[np.ndarray, ...]:
    size = s + n * ell
    a = rng.normal(size=(3 * size, size))
    dense = a.T @ a
    # keep the block-arrow pattern: no coupling between different images' local blocks
    for i in range(n):
        for j in range(n):
            if i != j:
                dense[s + i * ell : s + (i + 1) * ell, s + j * ell : s + (j + 1) * ell] = 0
    dense += size * np.eye(size)  # still positive definite
    g = rng.normal(size=size)
    hsl = np.stack([dense[:s, s + i * ell : s + (i + 1) * ell] for i in range(n)])
    hll = np.stack(
        [dense[s + i * ell : s + (i + 1) * ell, s + i * ell : s + (i + 1) * ell] for i in range(n)]
    )
    return dense, g, hsl, hll


def test_block_solver_equals_the_dense_solve() -> None:
    rng = np.random.default_rng(2)
    n, s, ell = 5, 3, 2
    dense, g, hsl, hll = block_arrow(rng, n, s, ell)
    system = BlockSystem(dense[:s, :s], hsl, hll, g[:s], g[s:].reshape(n, ell))
    free = np.ones(dense.shape[0], bool)
    for mu in (0.0, 0.5):
        damped = dense + mu * np.diag(np.diag(dense))
        step = system.solve(mu, free)
        assert step is not None
        np.testing.assert_allclose(step, -np.linalg.solve(damped, g), rtol=1e-10, atol=1e-12)
        assert system.curvature(step) == pytest.approx(float(step @ dense @ step), rel=1e-12)
    np.testing.assert_allclose(system.gradient(), g)
    np.testing.assert_allclose(system.diagonal(), np.diag(dense))
    # a frozen parameter: its step is 0 and the others solve the reduced system
    free[s + 1] = False
    step = system.solve(0.0, free)
    assert step is not None
    keep = np.flatnonzero(free)
    assert step[s + 1] == 0.0
    np.testing.assert_allclose(
        step[keep], -np.linalg.solve(dense[np.ix_(keep, keep)], g[keep]), rtol=1e-10
    )


def test_joint_covariance_equals_the_dense_sandwich() -> None:
    """The per-image marginals formed by blocks equal ``H⁻¹ B H⁻¹`` of the dense matrices."""
    from pfields.calibration import many

    cams = frames(3, 3)
    fields = [
        perturb_field(pf.perspective_field(c), 10 + i, sigma_px=2.0) for i, c in enumerate(cams)
    ]
    captured = {}
    original = many.joint_covariance

    def spy(joint, point):
        captured["joint"], captured["point"] = joint, point
        return original(joint, point)

    many.joint_covariance = spy
    try:
        res = calibrate_many(fields)
    finally:
        many.joint_covariance = original
    joint, point = captured["joint"], captured["point"]
    lay = joint.layout
    from pfields.calibration.uncertainty import estimate_correlation, score_covariance

    dense_h = np.zeros((lay.size, lay.size))
    dense_b = np.zeros((lay.size, lay.size))
    places = []
    for i, (fit, p) in enumerate(zip(joint.fits, point.points, strict=True)):
        # where each entry of image i's θ sits in the joint vector
        place = np.empty(lay.shared + lay.local, dtype=int)
        place[lay.shared_index] = np.arange(lay.shared)
        place[lay.local_index] = lay.shared + i * lay.local + np.arange(lay.local)
        corr = estimate_correlation(fit.samples, p.influence, p.jacobian, p.curvature_weight)
        dense_h[np.ix_(place, place)] += p.normal.hessian
        dense_b[np.ix_(place, place)] += score_covariance(corr, fit.samples, p.jacobian)
        places.append(place)
    inv = np.linalg.inv(dense_h)
    cov = inv @ dense_b @ inv
    for place, result in zip(places, res.results, strict=True):
        np.testing.assert_allclose(
            result.covariance, cov[np.ix_(place, place)], rtol=1e-8, atol=1e-16
        )


def test_sharing_beats_each_frame_alone() -> None:
    """10 frames of one camera with the protocol's noise: the shared principal point and
    vfov are several times better than the frames' own estimates (median over frames)."""
    cams = frames(10, 4, size=(96, 72), vfov=50.0, cx=55.0, cy=30.0)
    fields = [
        perturb_field(pf.perspective_field(c), 20 + i, sigma_px=3.0) for i, c in enumerate(cams)
    ]
    joint = calibrate_many(fields)
    assert joint.success, joint.message
    singles = [calibrate(f).camera for f in fields]
    single_cx = np.median([abs(s.cx - 55.0) for s in singles])
    single_vfov = np.median([abs(centered_vfov(s) - centered_vfov(cams[0])) for s in singles])
    est = joint.cameras[0]
    assert abs(est.cx - 55.0) < single_cx
    assert abs(centered_vfov(est) - centered_vfov(cams[0])) < single_vfov
    # and the joint stderr of the shared parameters is below every frame's own
    assert joint.shared_stderr["cx"] < min(calibrate(f).stderr["cx"] for f in fields[:3])


def test_fields_left_out_and_bad_input() -> None:
    cams = frames(3, 5)
    fields = [pf.perspective_field(c) for c in cams]
    invalid = pf.PerspectiveField(np.full((72, 96, 2), np.nan), np.full((72, 96), np.nan))
    res = calibrate_many([fields[0], invalid, fields[2]])
    assert not res.success
    assert "field 1: left out" in res.message
    assert res.results[1].camera is None
    pft.assert_cameras_close(res.cameras[2], cams[2], angle_atol=1e-9, pixel_atol=1e-7)
    with pytest.raises(pf.InvalidInputError, match="same size"):
        calibrate_many([fields[0], fields[0][:, :50]])
    with pytest.raises(pf.InvalidInputError, match="shared names"):
        calibrate_many(fields, shared=("xi",))
    with pytest.raises(pf.InvalidTypeError, match="sequence of names"):
        calibrate_many(fields, shared="focal")
    with pytest.raises(pf.InvalidInputError, match="at least one field"):
        calibrate_many([])
    with pytest.raises(pf.InvalidTypeError, match="sequence of PerspectiveField"):
        calibrate_many(fields[0])  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="one entry per field"):
        calibrate_many(fields, masks=[None, None])


def test_shared_orientation_and_priors() -> None:
    """Anything may be shared (a camera on a tripod shares its roll); a prior on a shared
    parameter counts once."""
    rng = np.random.default_rng(6)
    cams = [
        pf.Pinhole.from_degrees(
            80, 60, vfov_deg=rng.uniform(50, 70), roll_deg=7, pitch_deg=15, cx=38.0
        )
        for _ in range(3)
    ]
    res = calibrate_many([pf.perspective_field(c) for c in cams], shared=("roll", "cx", "cy"))
    assert res.success, res.message
    assert all(abs(c.roll - math.radians(7)) < 1e-9 for c in res.cameras)
    assert len({round(c.fx, 6) for c in res.cameras}) == 3  # focals per image
    fields = [
        perturb_field(pf.perspective_field(c), 30 + i, sigma_px=2.0)
        for i, c in enumerate(frames(3, 7))
    ]
    free = calibrate_many(fields)
    with_prior = calibrate_many(fields, priors={"cx": (40.0, 2.0)})
    assert with_prior.shared_stderr["cx"] < free.shared_stderr["cx"]


def test_frame_hessians_are_the_joint_marginals_and_name_the_unseparated() -> None:
    """Each frame's Hessian with the others eliminated inverts to the marginal of the dense
    joint inverse Hessian; up vectors alone (the vertical vanishing point of each frame)
    leave the focal and principal point unseparated in every frame, as for ``calibrate``,
    and a prior on ``cx`` separates it."""
    from pfields.calibration import many

    cams = frames(3, 3)
    fields = [
        perturb_field(pf.perspective_field(c), 10 + i, sigma_px=2.0) for i, c in enumerate(cams)
    ]
    captured = {}
    original = many.frame_hessians

    def spy(joint, point):
        captured["joint"], captured["point"] = joint, point
        captured["out"] = original(joint, point)
        return captured["out"]

    many.frame_hessians = spy
    try:
        res = calibrate_many(fields)
    finally:
        many.frame_hessians = original
    joint, point = captured["joint"], captured["point"]
    lay = joint.layout
    dense = np.zeros((lay.size, lay.size))
    places = []
    for i, p in enumerate(point.points):
        place = np.empty(lay.shared + lay.local, dtype=int)
        place[lay.shared_index] = np.arange(lay.shared)
        place[lay.local_index] = lay.shared + i * lay.local + np.arange(lay.local)
        dense[np.ix_(place, place)] += p.normal.hessian
        places.append(place)
    inv = np.linalg.inv(dense)
    for place, hessian, result in zip(places, captured["out"], res.results, strict=True):
        np.testing.assert_allclose(np.linalg.inv(hessian), inv[np.ix_(place, place)], rtol=1e-7)
        assert result.unseparated == ()
        assert math.isfinite(result.condition_number)
    alone = calibrate(fields[0], up_weight=1.0)
    up_only = calibrate_many(fields, up_weight=1.0)
    assert not up_only.success
    for result in up_only.results:
        assert result.unseparated == alone.unseparated == ("roll", "pitch", "log_focal", "cx", "cy")
    with_prior = calibrate_many(fields, up_weight=1.0, priors={"cx": (40.0, 5.0)})
    for result in with_prior.results:
        assert "cx" not in result.unseparated
        assert "log_focal" in result.unseparated
