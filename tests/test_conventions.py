"""One named test per row of the conventions table (DESIGN.md §1, docs/conventions.md)."""

import math

import numpy as np
import pytest

import pfields as pf
from pfields.conventions import opencv_from_pixels, pixel_centers, pixels_from_opencv


def centre_field(cam):
    return pf.perspective_at(cam, np.array([cam.cx, cam.cy]))


def test_pixel_centres_are_at_half_integers():
    xy = pixel_centers(4, 3)
    assert xy.shape == (3, 4, 2)
    assert xy[0, 0].tolist() == [0.5, 0.5]
    assert xy[2, 3].tolist() == [3.5, 2.5]
    field = pf.perspective_field(pf.Pinhole(4, 3, 2.0, 2.0, 2.0, 1.5, roll=0.3, pitch=0.2))
    at = pf.perspective_at(pf.Pinhole(4, 3, 2.0, 2.0, 2.0, 1.5, roll=0.3, pitch=0.2), xy)
    np.testing.assert_allclose(field.up, at.up, atol=1e-12)


def test_centred_principal_point_is_half_the_size():
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60)
    assert (cam.cx, cam.cy) == (320.0, 240.0)


def test_opencv_pixel_centres_differ_by_half():
    np.testing.assert_array_equal(opencv_from_pixels([[0.5, 0.5]]), [[0.0, 0.0]])
    np.testing.assert_array_equal(pixels_from_opencv([[0.0, 0.0]]), [[0.5, 0.5]])


def test_camera_frame_is_x_right_y_down_z_forward():
    cam = pf.Pinhole(100, 100, 50.0, 50.0, 50.0, 50.0)
    xy, valid = cam.project(np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, -1.0]]))
    assert xy[0, 0] > 50
    assert xy[0, 1] == 50
    assert xy[1, 1] > 50
    assert xy[1, 0] == 50
    assert valid.tolist() == [True, True, False]  # behind the camera: -z


def test_world_up_formula():
    r, p = 0.3, -0.4
    np.testing.assert_allclose(
        pf.up_direction(r, p),
        [-math.sin(r) * math.cos(p), -math.cos(r) * math.cos(p), math.sin(p)],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        pf.camera_from_world(r, p) @ np.array([0.0, -1.0, 0.0]), pf.up_direction(r, p), atol=1e-15
    )


def test_positive_pitch_puts_horizon_below_centre():
    cam = pf.Pinhole.from_degrees(64, 64, vfov_deg=60, pitch_deg=20)
    field = pf.perspective_field(cam)
    column = field.latitude[:, 32]
    assert column[32] > 0  # the centre looks above the horizon
    horizon_row = np.argmin(np.abs(column))
    assert horizon_row > 32  # the horizon lies below the centre


def test_latitude_at_principal_point_equals_pitch():
    cam = pf.Pinhole(64, 48, 40.0, 40.0, 20.3, 30.1, roll=0.7, pitch=0.35)
    assert float(centre_field(cam).latitude) == pytest.approx(0.35, abs=1e-14)


def test_positive_roll_tilts_up_left():
    roll = math.radians(10)
    cam = pf.Pinhole.from_fov(64, 64, 1.0, roll=roll, pitch=0.2)
    up = centre_field(cam).up
    np.testing.assert_allclose(up, [-math.sin(roll), -math.cos(roll)], atol=1e-14)
    assert up[0] < 0  # leans to the image left


def test_upright_camera_has_up_minus_y_everywhere():
    field = pf.perspective_field(pf.Pinhole.from_degrees(32, 24, vfov_deg=70))
    np.testing.assert_allclose(field.up[:, :, 0], 0.0, atol=1e-15)
    np.testing.assert_allclose(field.up[:, :, 1], -1.0, atol=1e-15)


def test_latitude_is_positive_above_the_horizon_and_bounded():
    field = pf.perspective_field(pf.Equirectangular.panorama(64, 32))
    assert (field.latitude[:16] > 0).all()
    assert (field.latitude[16:] < 0).all()
    assert np.abs(field.latitude).max() <= math.pi / 2


def test_vfov_is_angle_between_top_and_bottom_edge_rays():
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=50)
    rays, _ = cam.unproject(np.array([[32.0, 0.0], [32.0, 48.0]]))
    assert math.acos(float(rays[0] @ rays[1])) == pytest.approx(math.radians(50), abs=1e-12)
    assert cam.vfov == pytest.approx(math.radians(50), abs=1e-14)


def test_yaw_turns_the_optical_axis_toward_world_plus_x():
    rotation = pf.camera_from_world(0.0, 0.0, yaw=math.pi / 2)
    axis_in_world = rotation.T @ np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(axis_in_world, [1.0, 0.0, 0.0], atol=1e-15)


def test_roll_pitch_from_up_inverts_up_direction():
    for r, p in [(0.3, -0.2), (2.5, 0.1), (-3.0, 1.2)]:
        assert pf.roll_pitch_from_up(pf.up_direction(r, p)) == pytest.approx((r, p), abs=1e-14)
