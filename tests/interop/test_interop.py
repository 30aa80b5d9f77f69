"""Interop: round trips, and each tool's conventions against an independent transcription."""

import math

import cv2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.cameras import camera_from_world
from pfields.interop import geocalib, opencv, perspective2d, py360convert
from pfields.testing import assert_cameras_close, assert_fields_close


def _angle(a, b):
    """Angle between unit 3-vectors ``(..., 3)``, radians."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


# -- perspective2d ------------------------------------------------------------------------

params = st.fixed_dictionaries(
    {
        "width": st.integers(2, 64),
        "height": st.integers(2, 64),
        "roll_deg": st.floats(-179, 179),
        "pitch_deg": st.floats(-89, 89),
        "rel_focal": st.floats(0.3, 3.0),
        "rel_cx": st.floats(-0.3, 0.3),
        "rel_cy": st.floats(-0.3, 0.3),
    }
)


@given(params)
def test_perspective2d_round_trip(p):
    cam = perspective2d.camera_from_params(**p)
    back = perspective2d.params_from_camera(cam)
    for key, value in p.items():
        assert getattr(back, key) == pytest.approx(value, rel=1e-12, abs=1e-12), key
    # The vfov and FoV* routes rebuild the same camera.
    common = {k: v for k, v in p.items() if k != "rel_focal"}
    by_vfov = perspective2d.camera_from_params(**common, vfov_deg=back.vfov_deg)
    by_fov_star = perspective2d.camera_from_params(**common, general_vfov_deg=back.general_vfov_deg)
    assert_cameras_close(by_vfov, cam, rtol=1e-12)
    assert_cameras_close(by_fov_star, cam, rtol=1e-9)
    assert back.general_vfov_deg == pytest.approx(math.degrees(pf.general_vfov(cam)), abs=1e-12)


def _their_latitude_deg(p):
    """get_lat_general of perspective2d/utils/panocam.py, transcribed: degrees, (H, W)."""
    w, h = p["width"], p["height"]
    f = p["rel_focal"] * h
    cx, cy = (p["rel_cx"] + 0.5) * w, (p["rel_cy"] + 0.5) * h
    r, e = math.radians(p["roll_deg"]), math.radians(p["pitch_deg"])
    x, y = np.meshgrid(np.linspace(-cx, w - cx, w) / f, np.linspace(-cy, h - cy, h) / f)
    x_world = x * math.cos(r) - y * math.sin(r)
    y_world = x * math.cos(e) * math.sin(r) + y * math.cos(e) * math.cos(r) - math.sin(e)
    z_world = x * math.sin(e) * math.sin(r) + y * math.sin(e) * math.cos(r) + math.cos(e)
    return -np.degrees(np.arctan2(y_world, np.hypot(x_world, z_world)))


def _their_up(p):
    """get_up_general of perspective2d/utils/panocam.py, transcribed: (H, W, 2)."""
    w, h = p["width"], p["height"]
    f = p["rel_focal"] * h
    cx, cy = (p["rel_cx"] + 0.5) * w, (p["rel_cy"] + 0.5) * h
    r, e = math.radians(p["roll_deg"]), math.radians(p["pitch_deg"])
    xs = np.linspace(-0.5 * w + 0.5, 0.5 * w - 0.5, w) + 0.5 * w
    ys = np.linspace(-0.5 * h + 0.5, 0.5 * h - 0.5, h) + 0.5 * h
    xy = np.stack(np.meshgrid(xs, ys), axis=-1)
    if e == 0:
        up = np.broadcast_to([-math.sin(r), -math.cos(r)], xy.shape)
    else:
        vvp = np.array(
            [
                math.sin(r) * math.cos(e) * f / -math.sin(e) + cx,
                math.cos(r) * math.cos(e) * f / -math.sin(e) + cy,
            ]
        )
        up = (vvp - xy) * np.sign(e)
    return up / np.linalg.norm(up, axis=-1, keepdims=True)


# Their up formula divides by sin(pitch) and overflows for |pitch| < ~1e-150: keep away.
their_params = params.filter(lambda p: p["pitch_deg"] == 0 or abs(p["pitch_deg"]) > 1e-6)


@given(their_params)
def test_perspective2d_ground_truth_matches_their_generators(p):
    cam = perspective2d.camera_from_params(**p)
    field = perspective2d.ground_truth_field(cam)
    theirs = pf.PerspectiveField(_their_up(p), np.radians(_their_latitude_deg(p)))
    # Both are closed forms in float64; their latitude uses atan2, so no loss near ±90°.
    assert_fields_close(field, theirs, up_atol=1e-9, latitude_atol=1e-9, valid=field.valid)
    assert field.valid.sum() >= field.valid.size - 4  # only a vertical vanishing point


@pytest.mark.parametrize("roll_deg", [-30.0, 0.0, 25.0])
@pytest.mark.parametrize("pitch_deg", [-40.0, 0.0, 35.0])
def test_perspective2d_signs(roll_deg, pitch_deg):
    p = {"width": 9, "height": 7, "roll_deg": roll_deg, "pitch_deg": pitch_deg, "rel_focal": 1.0}
    cam = perspective2d.camera_from_params(**p)
    assert (cam.roll, cam.pitch) == (math.radians(roll_deg), math.radians(pitch_deg))
    # The centre pixel (4, 3) of a 9 × 7 centred camera is the principal point.
    up = _their_up({**p, "rel_cx": 0.0, "rel_cy": 0.0})[3, 4]
    r = math.radians(roll_deg)
    np.testing.assert_allclose(up, [-math.sin(r), -math.cos(r)], atol=1e-12)
    np.testing.assert_allclose(pf.perspective_field(cam).up[3, 4], up, atol=1e-12)


def test_latitude_grid_is_edge_to_edge():
    xy = perspective2d.latitude_grid(5, 3)
    assert xy.shape == (3, 5, 2)
    np.testing.assert_array_equal(xy[0, :, 0], [0.0, 1.25, 2.5, 3.75, 5.0])
    np.testing.assert_array_equal(xy[:, 0, 1], [0.0, 1.5, 3.0])
    assert perspective2d.latitude_grid(1, 1).tolist() == [[[0.0, 0.0]]]
    assert perspective2d.latitude_grid(4, 4, np.float32).dtype == np.float32


def test_latitude_grid_differs_from_pixel_centres_by_up_to_about_a_degree():
    # The grid moves the sample at the image edge by half a pixel; on a 32-pixel-high
    # 60° image one pixel spans about 60/32 ≈ 1.9°, so the edge rows differ by ~0.9°.
    cam = perspective2d.camera_from_params(
        width=32, height=32, roll_deg=0, pitch_deg=0, vfov_deg=60
    )
    theirs = perspective2d.ground_truth_field(cam)
    ours = pf.perspective_field(cam)
    diff = np.degrees(np.abs(theirs.latitude - ours.latitude))
    assert 0.7 < diff.max() < 1.0
    assert diff[16].max() < 0.05  # rows near the centre nearly agree
    np.testing.assert_array_equal(theirs.up, ours.up)


def test_field_from_prediction_round_trip():
    cam = pf.Pinhole.from_degrees(12, 10, vfov_deg=60, roll_deg=5, pitch_deg=20)
    field = pf.perspective_field(cam, dtype=np.float32)
    gravity, latitude_deg = perspective2d.prediction_from_field(field)
    assert gravity.shape == (2, 10, 12)
    assert latitude_deg.shape == (10, 12)
    assert gravity.dtype == latitude_deg.dtype == np.float32
    back = perspective2d.field_from_prediction(gravity, latitude_deg)
    assert back.dtype == np.float32
    assert_fields_close(back, field, up_atol=1e-6, latitude_atol=1e-6)
    # Non-unit vectors are normalised; NaN pixels become invalid.
    g = 3.0 * gravity.astype(np.float64)
    g[:, 0, 0] = np.nan
    f2 = perspective2d.field_from_prediction(g, latitude_deg)
    assert not f2.valid[0, 0]
    assert f2.valid.sum() == f2.valid.size - 1


def test_perspective2d_bad_input():
    base = {"width": 10, "height": 8, "roll_deg": 0, "pitch_deg": 0}
    with pytest.raises(pf.InvalidInputError, match="exactly one of rel_focal"):
        perspective2d.camera_from_params(**base)
    with pytest.raises(pf.InvalidInputError, match="exactly one of rel_focal"):
        perspective2d.camera_from_params(**base, rel_focal=1.0, vfov_deg=60)
    with pytest.raises(pf.InvalidInputError, match=r"vfov_deg must lie in \(0, 180\)"):
        perspective2d.camera_from_params(**base, vfov_deg=200)
    with pytest.raises(pf.InvalidInputError, match=r"roll_deg must lie in \[-360, 360\]"):
        perspective2d.camera_from_params(**{**base, "roll_deg": 400}, rel_focal=1)
    with pytest.raises(pf.InvalidInputError, match="pitch_deg must lie in"):
        perspective2d.camera_from_params(**{**base, "pitch_deg": 100}, rel_focal=1)
    with pytest.raises(pf.InvalidInputError, match="wider than any pinhole"):
        # A principal point far above the image: FoV* has a maximum below 180°.
        perspective2d.camera_from_params(**base, general_vfov_deg=170, rel_cy=-3.0)
    with pytest.raises(pf.InvalidInputError, match="square pixels"):
        perspective2d.params_from_camera(pf.Pinhole(10, 8, 5.0, 6.0, 5.0, 4.0))
    with pytest.raises(pf.InvalidTypeError, match="must be a Pinhole"):
        perspective2d.params_from_camera(pf.Equirectangular.panorama(8, 4))
    with pytest.raises(pf.InvalidInputError, match=r"gravity must have shape \(2, H, W\)"):
        perspective2d.field_from_prediction(np.zeros((4, 5, 2)), np.zeros((4, 5)))
    with pytest.raises(pf.InvalidInputError, match="latitude_deg must have shape"):
        perspective2d.field_from_prediction(np.ones((2, 4, 5)), np.zeros((5, 4)))


def test_small_vfov_deg_is_degrees():
    base = {"width": 10, "height": 8, "roll_deg": 0, "pitch_deg": 0}
    cam = perspective2d.camera_from_params(**base, vfov_deg=1.0)
    assert cam.vfov == pytest.approx(math.radians(1.0), rel=1e-12)
    with pytest.raises(pf.InvalidInputError, match=r"got -1"):
        perspective2d.camera_from_params(**base, vfov_deg=-1.0)


# -- geocalib -----------------------------------------------------------------------------


def _geocalib_roll(g):
    """Gravity.roll of geocalib/gravity.py, transcribed (eps = 1e-4 dropped)."""
    x, y, z = g
    roll = math.asin(-x / math.sqrt(1 - z * z))
    return roll if y < 0 else -roll - math.pi * np.sign(x)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5))
def test_geocalib_gravity_round_trip(roll, pitch):
    g = geocalib.gravity_from_roll_pitch(roll, pitch)
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    np.testing.assert_allclose(g, [-sr * cp, -cr * cp, sp], atol=1e-15)  # Gravity.from_rp
    np.testing.assert_array_equal(g, pf.up_direction(roll, pitch))
    r, p = geocalib.roll_pitch_from_gravity(5.0 * g)
    assert p == pytest.approx(math.asin(g[2]), abs=1e-9)  # Gravity.pitch
    assert abs(math.remainder(r - roll, 2 * math.pi)) < 1e-9
    if abs(g[0]) > 1e-6 or g[1] < 0:
        assert abs(math.remainder(r - _geocalib_roll(g), 2 * math.pi)) < 1e-7


def test_geocalib_vector_round_trip_and_offset():
    vector = np.array([64.0, 48.0, 50.0, 52.0, 31.5, 20.25, 0.0, 0.0])
    cam = geocalib.camera_from_vector(vector, roll=0.2, pitch=-0.1)
    assert (cam.cx, cam.cy) == (32.0, 20.75)
    assert (cam.roll, cam.pitch) == (0.2, -0.1)
    np.testing.assert_array_equal(geocalib.vector_from_camera(cam), vector)
    six = geocalib.camera_from_vector(vector[:6])
    assert six.cx == cam.cx


def test_geocalib_fields_agree_with_theirs():
    # GeoCalib: pixel grid arange(0, w), uv = (xy − c)/f, up ∝ (a, b) − c·uv, latitude
    # asin(normalize(uv, 1) · vec3d), with vec3d = Gravity.from_rp(roll, pitch).
    vector = np.array([20.0, 14.0, 17.0, 17.0, 9.0, 7.5, 0.0, 0.0])
    roll, pitch = 0.3, -0.4
    cam = geocalib.camera_from_vector(vector, roll=roll, pitch=pitch)
    g = geocalib.gravity_from_roll_pitch(roll, pitch)
    x, y = np.meshgrid(np.arange(20.0), np.arange(14.0))
    uv = np.stack([(x - vector[4]) / vector[2], (y - vector[5]) / vector[3]], axis=-1)
    up = g[:2] - g[2] * uv
    rays = np.concatenate([uv, np.ones_like(uv[..., :1])], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    theirs = pf.PerspectiveField(up, np.arcsin(rays @ g))
    assert_fields_close(pf.perspective_field(cam), theirs, up_atol=1e-12, latitude_atol=1e-12)


def test_geocalib_bad_input():
    with pytest.raises(pf.InvalidInputError, match="GeoCalib's pinhole does not use k1"):
        geocalib.camera_from_vector([64, 48, 50, 50, 32, 24, 0.1, 0])
    with pytest.raises(pf.InvalidInputError, match=r"shape \(6,\), \(7,\) or \(8,\)"):
        geocalib.camera_from_vector([64, 48, 50, 50, 32])
    with pytest.raises(pf.InvalidInputError, match="whole pixels"):
        geocalib.camera_from_vector([64.5, 48, 50, 50, 32, 24])
    with pytest.raises(pf.InvalidTypeError, match="GeoCalib has no model of a Equirectangular"):
        geocalib.vector_from_camera(pf.Equirectangular.panorama(8, 4))
    with pytest.raises(pf.InvalidInputError, match="non-zero 3-vector"):
        geocalib.roll_pitch_from_gravity([0, 0, 0])


# -- opencv -------------------------------------------------------------------------------


@given(st.floats(5, 500), st.floats(5, 500), st.floats(-50, 100), st.floats(-50, 100))
def test_opencv_round_trip(fx, fy, cx, cy):
    k = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    cam = opencv.camera_from_matrix(k, 64, 48)
    assert (cam.cx, cam.cy) == (cx + 0.5, cy + 0.5)
    np.testing.assert_allclose(opencv.matrix_from_camera(cam), k, rtol=0, atol=1e-13)
    np.testing.assert_allclose(opencv.camera_from_matrix(3 * k, 64, 48).cx, cam.cx, rtol=1e-15)


def test_opencv_projection_agrees_with_cv2():
    k = np.array([[300.0, 0, 319.5], [0, 280.0, 241.0], [0, 0, 1]])
    cam = opencv.camera_from_matrix(k, 640, 480)
    points = np.random.default_rng(0).normal(size=(50, 3)) + np.array([0.0, 0.0, 5.0])
    theirs, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), k, None)
    ours, valid = cam.project(points)
    assert valid.all()
    np.testing.assert_allclose(ours - 0.5, theirs[:, 0, :], atol=1e-9)


def test_opencv_bad_input():
    with pytest.raises(pf.InvalidInputError, match="skew"):
        opencv.camera_from_matrix([[100, 1, 50], [0, 100, 50], [0, 0, 1]], 100, 100)
    with pytest.raises(pf.InvalidInputError, match="upper triangular"):
        opencv.camera_from_matrix([[100, 0, 50], [0, 100, 50], [0.1, 0, 1]], 100, 100)
    with pytest.raises(pf.InvalidInputError, match=r"shape \(3, 3\)"):
        opencv.camera_from_matrix(np.eye(4), 100, 100)
    with pytest.raises(pf.InvalidInputError, match="positive focal"):
        opencv.camera_from_matrix([[-100, 0, 50], [0, 100, 50], [0, 0, 1]], 100, 100)
    with pytest.raises(pf.InvalidTypeError, match="must be a Pinhole"):
        opencv.matrix_from_camera(pf.Equirectangular.panorama(8, 4))


# -- py360convert -------------------------------------------------------------------------


def test_e2p_arguments_round_trip():
    cam, yaw = py360convert.camera_from_e2p(
        fov_deg=(80, 55), u_deg=-120, v_deg=30, out_hw=(30, 40), in_rot_deg=-15
    )
    assert cam.fx == pytest.approx(39 / (2 * math.tan(math.radians(40))), rel=1e-15)
    assert cam.fy == pytest.approx(29 / (2 * math.tan(math.radians(27.5))), rel=1e-15)
    assert (cam.cx, cam.cy) == (20.0, 15.0)
    assert yaw == pytest.approx(math.radians(-120))
    args = py360convert.e2p_from_camera(cam, yaw)
    assert args["out_hw"] == (30, 40)
    np.testing.assert_allclose(args["fov_deg"], (80, 55), rtol=1e-13)
    assert args["u_deg"] == pytest.approx(-120)
    assert args["v_deg"] == pytest.approx(30)
    assert args["in_rot_deg"] == pytest.approx(-15)
    square, _ = py360convert.camera_from_e2p(fov_deg=60, u_deg=0, v_deg=0, out_hw=(20, 20))
    assert square.fx == square.fy


def test_e2p_bad_input():
    with pytest.raises(pf.InvalidInputError, match="at least"):
        py360convert.camera_from_e2p(fov_deg=60, u_deg=0, v_deg=0, out_hw=(1, 20))
    with pytest.raises(pf.InvalidInputError, match="v_deg must lie in"):
        py360convert.camera_from_e2p(fov_deg=60, u_deg=0, v_deg=95, out_hw=(10, 20))
    with pytest.raises(pf.InvalidInputError, match="fov_deg"):
        py360convert.camera_from_e2p(fov_deg=(60, 50, 40), u_deg=0, v_deg=0, out_hw=(10, 20))
    with pytest.raises(pf.InvalidInputError, match=r"fov_deg\[1\] must lie in"):
        py360convert.camera_from_e2p(fov_deg=(60, 190), u_deg=0, v_deg=0, out_hw=(10, 20))
    with pytest.raises(pf.InvalidInputError, match="in_rot_deg must lie in"):
        py360convert.camera_from_e2p(fov_deg=60, u_deg=0, v_deg=0, out_hw=(10, 20), in_rot_deg=720)
    shifted = pf.Pinhole.from_degrees(20, 10, vfov_deg=60, cx=12.0)
    with pytest.raises(pf.InvalidInputError, match="centred principal point"):
        py360convert.e2p_from_camera(shifted)


E2P_CASES = [
    # (fov_deg, u_deg, v_deg, in_rot_deg, out_hw): each sign of each angle, and h ≠ v fov.
    ((70, 50), 30.0, 20.0, 15.0, (21, 31)),
    ((70, 50), -40.0, -25.0, -20.0, (21, 31)),
    (60, 150.0, 10.0, 40.0, (16, 16)),
    ((90, 40), -170.0, -5.0, -35.0, (12, 26)),
]


@pytest.fixture(scope="module")
def direction_panorama():
    """A 1024 × 512 panorama whose pixels hold their own world direction (pfields frame)."""
    pano = pf.Equirectangular.panorama(1024, 512)
    rays, _ = pano.unproject(pf.conventions.pixel_centers(1024, 512))
    return rays


@pytest.mark.parametrize(("fov_deg", "u_deg", "v_deg", "in_rot_deg", "out_hw"), E2P_CASES)
def test_e2p_directions_match_pfields(
    direction_panorama, fov_deg, u_deg, v_deg, in_rot_deg, out_hw
):
    p360 = pytest.importorskip("py360convert")
    kwargs = {
        "fov_deg": fov_deg,
        "u_deg": u_deg,
        "v_deg": v_deg,
        "out_hw": out_hw,
        "in_rot_deg": in_rot_deg,
    }
    seen = p360.e2p(direction_panorama, **kwargs, mode="bilinear")
    seen = seen / np.linalg.norm(seen, axis=-1, keepdims=True)
    cam, yaw = py360convert.camera_from_e2p(**kwargs)
    rays, valid = cam.unproject(pf.conventions.pixel_centers(cam.width, cam.height))
    assert valid.all()
    world = rays @ camera_from_world(cam.roll, cam.pitch, yaw)  # R.T @ ray, per pixel
    # Tolerance: e2p samples through cv2.remap, whose maps are fixed point with 1/32 pixel
    # steps (≤ 1/64 px per axis ≈ 9.6e-5 rad on this 1024-wide panorama, ≤ 1.4e-4 rad in
    # 2-D); bilinear interpolation of the direction field adds ≤ Δ²/4 ≈ 1e-5 rad.
    err = _angle(world, seen)
    assert err.max() < 2e-4, math.degrees(err.max())
    # The pfields latitude of each output pixel is the latitude of what e2p shows there.
    field = pf.perspective_field(cam)
    np.testing.assert_allclose(field.latitude, np.arcsin(-seen[..., 1]), atol=2e-4)


def test_e2p_wrong_signs_would_be_caught(direction_panorama):
    p360 = pytest.importorskip("py360convert")
    kwargs = {"fov_deg": (70, 50), "u_deg": 30.0, "v_deg": 20.0, "out_hw": (21, 31)}
    seen = p360.e2p(direction_panorama, **kwargs, in_rot_deg=15.0)
    seen = seen / np.linalg.norm(seen, axis=-1, keepdims=True)
    cam, yaw = py360convert.camera_from_e2p(**kwargs, in_rot_deg=15.0)
    rays, _ = cam.unproject(pf.conventions.pixel_centers(cam.width, cam.height))
    for roll, pitch, y in (
        (-cam.roll, cam.pitch, yaw),
        (cam.roll, -cam.pitch, yaw),
        (cam.roll, cam.pitch, -yaw),
    ):
        world = rays @ camera_from_world(roll, pitch, y)
        assert _angle(world, seen).max() > math.radians(5)


@pytest.mark.parametrize("rel_cy", [-0.9, 0.7, 1.5])
def test_general_vfov_with_the_principal_point_outside_the_image(rel_cy):
    # FoV* then has two focal lengths; camera_from_params takes the longer one, and the
    # result has the requested FoV* whichever camera it came from.
    cam = perspective2d.camera_from_params(
        width=40, height=30, roll_deg=0, pitch_deg=0, rel_focal=1.2, rel_cy=rel_cy
    )
    fov_deg = math.degrees(pf.general_vfov(cam))
    again = perspective2d.camera_from_params(
        width=40, height=30, roll_deg=0, pitch_deg=0, general_vfov_deg=fov_deg, rel_cy=rel_cy
    )
    assert math.degrees(pf.general_vfov(again)) == pytest.approx(fov_deg, abs=1e-9)
    assert again.fy >= cam.fy * (1 - 1e-9)


def test_interop_does_not_import_the_tools():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "for name in ('py360convert', 'geocalib', 'perspective2d', 'torch', 'pycolmap',\n"
        "             'kornia'):\n"
        "    sys.modules[name] = None\n"
        "import pfields.interop as i\n"
        "print(sorted(i.__all__))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == (
        "['colmap', 'colmap_files', 'files', 'geocalib', 'kornia', 'load_any_camera', "
        "'load_any_field', 'names', 'opencv', 'opencv_files', 'perspective2d', 'py360convert']"
    )
