import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.fields import ZENITH_TOLERANCE

ALL_MODELS = pft.cameras(max_size=24)


@given(cam=pft.cameras(models=("pinhole",), max_size=40))
def test_pinhole_closed_form_equals_finite_difference(cam):
    closed = pf.perspective_field(cam, method="closed_form")
    fd = pf.perspective_field(cam, method="finite_difference")
    pft.assert_fields_close(closed, fd, up_atol=1e-9, latitude_atol=1e-9)


@given(
    cam=pft.cameras(
        models=("unified", "equirectangular"),
        max_size=32,
        parameters={"xi": (0.0, 1.0)},
        vfov=(0.3, 2.0),
    )
)
def test_other_closed_forms_equal_finite_difference(cam):
    # Finite differences err by O(h² · curvature); away from an equirectangular camera's
    # poles and a unified camera's rim that is below 1e-9 rad.
    closed = pf.perspective_field(cam, method="closed_form")
    fd = pf.perspective_field(cam, method="finite_difference")
    pft.assert_fields_close(closed, fd, up_atol=1e-8, latitude_atol=1e-12)


def test_finite_difference_error_grows_only_near_equirectangular_poles():
    cam = pf.Equirectangular.panorama(256, 128, roll=0.2, pitch=0.3)
    closed = pf.perspective_field(cam)
    fd = pf.perspective_field(cam, method="finite_difference")
    error = np.abs(closed.up - fd.up).max(axis=(1, 2))
    assert error[8:-8].max() < 1e-9  # more than 11° from the camera's poles
    assert error.max() < 1e-4


@given(cam=pft.cameras(max_size=24), data=st.data())
def test_warped_closed_form_equals_finite_difference(cam, data):
    h = np.eye(3)
    h[2, :2] = data.draw(st.lists(st.floats(-2e-3, 2e-3), min_size=2, max_size=2))
    h[0, 1] = data.draw(st.floats(-0.3, 0.3))
    warped = pf.Warped(cam, h, cam.width, cam.height)
    closed = pf.perspective_field(warped)
    fd = pf.perspective_field(warped, method="finite_difference")
    valid = closed.valid & fd.valid
    assert (closed.valid == fd.valid).mean() > 0.9
    pft.assert_fields_close(closed, fd, up_atol=1e-6, latitude_atol=1e-12, valid=valid)


@given(cam=ALL_MODELS, method=st.sampled_from(["closed_form", "finite_difference"]))
def test_field_invariants(cam, method):
    field = pf.perspective_field(cam, method=method)
    v = field.valid
    np.testing.assert_allclose(np.linalg.norm(field.up[v], axis=-1), 1.0, atol=1e-12)
    assert (np.abs(field.latitude[v]) <= math.pi / 2).all()
    assert np.isnan(field.up[~v]).all()
    assert np.isnan(field.latitude[~v]).all()
    assert np.isfinite(field.up[v]).all()
    assert np.isfinite(field.latitude[v]).all()


@given(cam=ALL_MODELS)
def test_float32_is_float32_and_close_to_float64(cam):
    f64 = pf.perspective_field(cam)
    f32 = pf.perspective_field(cam, dtype=np.float32)
    assert f32.up.dtype == np.float32
    assert f32.latitude.dtype == np.float32
    pft.assert_fields_close(f32, f64, up_atol=1e-5, latitude_atol=1e-5)


def test_level_equirectangular_is_upright_with_linear_latitude():
    cam = pf.Equirectangular.panorama(64, 32)
    field = pf.perspective_field(cam)
    np.testing.assert_allclose(field.up[..., 0], 0.0, atol=1e-14)
    np.testing.assert_allclose(field.up[..., 1], -1.0, atol=1e-15)
    rows = np.arange(32) + 0.5
    expected = math.pi / 2 - rows * math.pi / 32
    np.testing.assert_allclose(field.latitude, np.repeat(expected[:, None], 64, axis=1), atol=1e-15)


@given(
    w=st.integers(2, 40),
    h=st.integers(2, 40),
    vfov=st.floats(0.3, 2.5),
    model=st.sampled_from(["pinhole", "unified"]),
)
def test_level_centred_camera_symmetries(w, h, vfov, model):
    if model == "pinhole":
        cam = pf.Pinhole.from_fov(w, h, vfov)
    else:
        cam = pf.UnifiedSpherical.from_fov(w, h, vfov, xi=0.7)
    field = pf.perspective_field(cam)
    # Latitudes antisymmetric about the middle row: row i and row H-1-i are opposite.
    np.testing.assert_allclose(field.latitude, -field.latitude[::-1], atol=1e-14)
    # Up vectors mirror-symmetric about the vertical centre line: ux flips, uy stays.
    np.testing.assert_allclose(field.up[:, :, 0], -field.up[:, ::-1, 0], atol=1e-14)
    np.testing.assert_allclose(field.up[:, :, 1], field.up[:, ::-1, 1], atol=1e-14)


def test_up_points_at_the_vertical_vanishing_point():
    cam = pf.Pinhole(64, 48, 40.0, 45.0, 30.0, 20.0, roll=0.3, pitch=0.6)
    a = cam.up_direction
    vp = np.array([cam.fx * a[0] / a[2] + cam.cx, cam.fy * a[1] / a[2] + cam.cy])
    field = pf.perspective_field(cam)
    xy = pf.conventions.pixel_centers(64, 48)
    towards = vp - xy
    towards /= np.linalg.norm(towards, axis=-1, keepdims=True)
    np.testing.assert_allclose(field.up, towards, atol=1e-12)  # pitch > 0: up is toward the VP


@pytest.mark.parametrize("method", ["closed_form", "finite_difference"])
def test_zenith_pixel_is_invalid_and_nan(method):
    # Pitch 90°: the zenith projects onto the principal point, the centre of pixel (2, 3).
    cam = pf.Pinhole(7, 5, 4.0, 4.0, 3.5, 2.5, pitch=math.pi / 2)
    field = pf.perspective_field(cam, method=method)
    assert not field.valid[2, 3]
    assert np.isnan(field.up[2, 3]).all()
    assert np.isnan(field.latitude[2, 3])
    assert field.valid.sum() == 34
    at = pf.perspective_at(cam, np.array([[3.5, 2.5], [3.5 + 1e-6, 2.5]]), method=method)
    assert at.valid.tolist() == [False, True]
    assert ZENITH_TOLERANCE < 1e-6 / 4


def test_fisheye_outside_image_circle_is_invalid_and_nan():
    cam = pf.UnifiedSpherical(64, 64, 10.0, 10.0, 32.0, 32.0, 2.0, pitch=0.3)
    field = pf.perspective_field(cam)
    xy = pf.conventions.pixel_centers(64, 64)
    radius = np.linalg.norm(xy - 32.0, axis=-1) / 10.0
    inside = radius < 1 / math.sqrt(3) - 1e-9
    assert (field.valid == inside).all()
    assert np.isnan(field.up[~inside]).all()
    assert np.isnan(field.latitude[~inside]).all()


@given(cam=ALL_MODELS, data=st.data())
def test_perspective_at_matches_perspective_field(cam, data):
    field = pf.perspective_field(cam)
    i = data.draw(st.integers(0, cam.height - 1))
    j = data.draw(st.integers(0, cam.width - 1))
    at = pf.perspective_at(cam, np.array([[[j + 0.5, i + 0.5]]]))
    assert at.shape == (1, 1)
    assert at.valid[0, 0] == field.valid[i, j]
    if field.valid[i, j]:
        np.testing.assert_allclose(at.up[0, 0], field.up[i, j], atol=1e-12)
        np.testing.assert_allclose(at.latitude[0, 0], field.latitude[i, j], atol=1e-14)


def test_perspective_at_keeps_dtype_and_shape():
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=10)
    at = pf.perspective_at(cam, np.zeros((3, 4, 2), dtype=np.float32))
    assert at.up.shape == (3, 4, 2)
    assert at.up.dtype == np.float32
    assert pf.perspective_at(cam, [[1, 2]]).dtype == np.float64


def test_bad_arguments():
    cam = pf.Pinhole.from_degrees(8, 8, vfov_deg=60)
    with pytest.raises(ValueError, match="method must be one of"):
        pf.perspective_field(cam, method="exact")
    with pytest.raises(ValueError, match="float32 or float64"):
        pf.perspective_field(cam, dtype=np.int32)
    with pytest.raises(TypeError, match="camera must be a pfields camera"):
        pf.perspective_field("pinhole")
    with pytest.raises(ValueError, match=r"xy must have shape \(\.\.\., 2\)"):
        pf.perspective_at(cam, np.zeros((4, 3)))


class TestPerspectiveField:
    def test_normalises_and_defaults_valid(self):
        f = pf.PerspectiveField(np.array([[3.0, -4.0], [np.nan, 0.0]]), np.array([0.5, 0.1]))
        np.testing.assert_allclose(f.up[0], [0.6, -0.8])
        assert f.valid.tolist() == [True, False]
        assert np.isnan(f.latitude[1])
        assert np.isnan(f.up[1]).all()

    def test_is_immutable_and_does_not_alias_inputs(self):
        up = np.array([[0.0, -2.0]])
        f = pf.PerspectiveField(up, np.array([0.0]))
        assert up[0, 1] == -2.0
        with pytest.raises(ValueError, match="read-only"):
            f.up[0, 0] = 1.0
        with pytest.raises(AttributeError):
            f.up = up

    def test_height_width_dtype_and_indexing(self):
        f = pf.perspective_field(pf.Pinhole.from_degrees(8, 6, vfov_deg=60), dtype=np.float32)
        assert (f.height, f.width, f.dtype) == (6, 8, np.float32)
        crop = f[1:3, 2:5]
        assert crop.shape == (2, 3)
        assert crop.up.shape == (2, 3, 2)
        assert f.astype(np.float64).dtype == np.float64
        with pytest.raises(ValueError, match="no height"):
            _ = pf.PerspectiveField(np.zeros((3, 2)) + 1, np.zeros(3)).height

    @pytest.mark.parametrize(
        ("up", "latitude", "valid", "match"),
        [
            (np.zeros((4, 4, 3)), np.zeros((4, 4)), None, "RGB image"),
            (np.ones((4, 4, 2)), np.zeros((4, 5)), None, "latitude must have shape"),
            (np.zeros((2, 2)), np.zeros(2), None, "non-zero"),
            (np.ones((2, 2)), np.array([0.1, 60.0]), None, "degrees"),
            (
                np.ones((2, 2)),
                np.array([0.1, np.nan]),
                np.array([True, True]),
                "finite where valid",
            ),
            (np.ones((2, 2)), np.zeros(2), np.array([1, 1]), "bool array"),
            (np.ones((2, 2)), np.zeros(2), np.array([True]), "valid must have shape"),
            (np.ones((2, 2), dtype=complex), np.zeros(2), None, "real numbers"),
        ],
    )
    def test_bad_input(self, up, latitude, valid, match):
        with pytest.raises(pf.PFieldsError, match=match):
            pf.PerspectiveField(up, latitude, valid)


@given(cam=pft.cameras(models=("pinhole", "equirectangular"), max_size=40))
def test_separable_grids_equal_the_generic_closed_form(cam):
    # perspective_field uses a separable per-row/per-column formula for these models;
    # perspective_at always takes the generic per-point route.
    grid = pf.perspective_field(cam)
    generic = pf.perspective_at(cam, pf.conventions.pixel_centers(cam.width, cam.height))
    pft.assert_fields_close(grid, generic, up_atol=1e-12, latitude_atol=1e-13)


@pytest.mark.parametrize("method", ["closed_form", "finite_difference"])
def test_warped_equirectangular_beyond_the_seam(method):
    # A panorama shifted right by a quarter turn: its right quarter lies beyond +180° of
    # longitude, where the base's projection of a ray returns the other representative.
    base = pf.Equirectangular(
        128, 64, 128 / (2 * math.pi), 64 / math.pi, 32.0, 32.0, roll=0.3, pitch=0.2
    )
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2e-4, 0.0, 1.0]])
    warped = pf.Warped(base, shift, 128, 64)
    field = pf.perspective_field(warped, method=method)
    # Independent route: finite differences of the composed projection, evaluated here by
    # hand with the base pixel under each warped pixel kept on its own branch.
    xy = pf.conventions.pixel_centers(128, 64)
    hinv = np.linalg.inv(warped.homography)
    homogeneous = np.concatenate([xy, np.ones((64, 128, 1))], axis=-1) @ hinv.T
    base_xy = homogeneous[..., :2] / homogeneous[..., 2:]
    assert (base_xy[..., 0] > 128 * 0.75 + 32).any()  # some pixels are beyond +180°
    base_field = pf.perspective_at(base, base_xy)
    # Push the base up vectors through the homography's Jacobian at each base pixel.
    h = warped.homography
    w = (base_xy @ h[2, :2] + h[2, 2])[..., None]
    p = np.concatenate([base_xy, np.ones((64, 128, 1))], axis=-1) @ h.T
    jac = (
        h[None, None, :2, :2] - (p[..., :2] / w)[..., :, None] * h[2, :2][None, None, None, :]
    ) / w[..., None]
    up = np.einsum("...ij,...j->...i", jac, base_field.up)
    expected = pf.PerspectiveField(up, base_field.latitude)
    # Finite differences err by up to ~2e-7 rad in the rows next to the base's poles.
    up_atol = 1e-9 if method == "closed_form" else 1e-6
    pft.assert_fields_close(field, expected, up_atol=up_atol, latitude_atol=1e-12)


@given(cam=pft.cameras(models=("warped",), max_size=24))
def test_strategy_warped_cameras_have_consistent_fields(cam):
    assert isinstance(cam, pf.Warped)
    closed = pf.perspective_field(cam)
    fd = pf.perspective_field(cam, method="finite_difference")
    both = closed.valid & fd.valid
    pft.assert_fields_close(closed, fd, up_atol=1e-6, latitude_atol=1e-12, valid=both)
