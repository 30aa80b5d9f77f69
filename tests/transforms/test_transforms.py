"""Tests of pfields.transforms: equivariance, laws, image alignment, cameras, bad input.

Tolerances: exact transforms (Crop, HFlip, VFlip, Rot90) must reproduce the transformed
camera's field to 1e-9 rad in float64 (``pft.assert_equivariant``'s ``EXACT_ATOL``);
resampling ones (Resize, Rotate, Homography) to the per-pixel interpolation bound of
``pft.equivariance_tolerance`` — ``2·[(|f_xx| + |f_yy|)/8 + (|f_x| + |f_y|)/64]`` in
source pixels (bilinear remainder plus OpenCV's 1/32-pixel position quantisation),
times the Jacobian's condition number for up vectors — and, for smooth fields at the
sizes tested (≥ 32 px, |roll| ≤ 45°, |pitch| ≤ 30°, vfov ≤ 80°, every
pixel ≥ 15° from the zenith and nadir), to a uniform 0.1°.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.cameras import Equirectangular, Pinhole, UnifiedSpherical, Warped
from pfields.errors import InvalidInputError, InvalidTypeError
from pfields.transforms import (
    Compose,
    Crop,
    HFlip,
    Homography,
    Resize,
    Rot90,
    Rotate,
    VFlip,
    random_crop,
    random_perspective,
)

ANGLE = 1e-9  # rad, float64 closed forms
#: Per resampling step, for smooth fields (measured worst: 0.106° in the derandomised
#: suite, 0.060° over 6,000 random single steps; docs/transforms.md).
SMOOTH_TOLERANCE = math.radians(0.12)


@st.composite
def any_camera(draw: st.DrawFn, min_size: int = 2, max_size: int = 32) -> pf.Camera:
    """Every model, including Warped cameras (over pinhole and unified bases)."""
    cam = draw(pft.cameras(min_size=min_size, max_size=max_size))
    if draw(st.booleans()) and not isinstance(cam, Equirectangular):
        h = draw(pft.homographies(cam.width, cam.height, strength=0.1))
        cam = Warped(cam, h, cam.width, cam.height)
    return cam


def coordinate_image(width: int, height: int, dtype: type = np.float64) -> np.ndarray:
    """An image whose two channels hold each pixel's own centre (x, y), pfields pixels."""
    xs, ys = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([xs, ys], axis=-1).astype(dtype)


def pixel_centres(width: int, height: int) -> np.ndarray:
    return coordinate_image(width, height)


# -- equivariance: one property per transform, every camera model -------------------------


@given(cam=any_camera(), data=st.data())
def test_crop_is_equivariant(cam, data):
    box = data.draw(pft.crops(cam.width, cam.height))
    pft.assert_equivariant(Crop(*box), cam)


@given(cam=any_camera())
def test_hflip_is_equivariant(cam):
    pft.assert_equivariant(HFlip(), cam)


@given(cam=any_camera())
def test_vflip_is_equivariant(cam):
    pft.assert_equivariant(VFlip(), cam)


@given(cam=any_camera(), k=st.integers(-5, 5))
def test_rot90_is_equivariant(cam, k):
    pft.assert_equivariant(Rot90(k), cam)


@given(
    cam=any_camera(min_size=4),
    width=st.integers(2, 40),
    height=st.integers(2, 40),
)
def test_resize_is_equivariant(cam, width, height):
    pft.assert_equivariant(Resize(width, height), cam)


@given(
    cam=any_camera(min_size=4),
    angle=st.floats(-math.pi, math.pi),
    offset=st.none() | st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
)
def test_rotate_is_equivariant(cam, angle, offset):
    centre = None if offset is None else (cam.width * (0.5 + offset[0]), cam.height * offset[1])
    pft.assert_equivariant(Rotate(angle, centre), cam)


@given(cam=any_camera(min_size=4), data=st.data())
def test_homography_is_equivariant(cam, data):
    h = data.draw(pft.homographies(cam.width, cam.height, strength=0.2))
    size = data.draw(st.tuples(st.integers(2, 40), st.integers(2, 40)))
    pft.assert_equivariant(Homography(h, *size), cam)


@given(t=pft.transforms(kinds=("compose",), max_steps=4), cam=any_camera(min_size=4))
def test_compose_is_equivariant(t, cam):
    pft.assert_equivariant(t, cam)


@given(
    t=pft.transforms(kinds=("resize", "rotate", "homography", "compose")),
    cam=pft.cameras(
        models=("pinhole", "unified", "equirectangular"),
        min_size=32,
        max_size=48,
        roll=(-math.pi / 4, math.pi / 4),
        pitch=(-math.pi / 6, math.pi / 6),
        vfov=(math.radians(30), math.radians(80)),
        parameters={"xi": (0.0, 1.0)},
    ),
)
@pytest.mark.slow
def test_resampling_of_smooth_fields_is_within_an_eighth_of_a_degree_per_step(t, cam):
    # Smooth: every pixel at least 15° from the zenith and nadir.
    latitude = pf.perspective_field(cam).latitude
    assume(np.nanmax(np.abs(latitude)) < math.radians(75))
    bound = t(cam.width, cam.height)
    assume(min(bound.output_size) >= 16)  # the claim is for images, not 4-pixel strips
    resampling = sum(not step.exact for step in bound.steps)
    pft.assert_equivariant(t, cam, atol=SMOOTH_TOLERANCE * max(1, resampling))


def test_derived_tolerance_is_small_for_smooth_fields():
    cam = Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=10, pitch_deg=15)
    t = Homography(pft.strategies._corner_homography(64, 48, [0.1, 0, -0.05, 0.1] * 2), 64, 48)
    up_tol, lat_tol = pft.equivariance_tolerance(t, cam)
    valid = t.field(pf.perspective_field(cam)).valid
    assert valid.mean() > 0.5
    assert np.degrees(up_tol[valid].max()) < 0.1
    assert np.degrees(lat_tol[valid].max()) < 0.1


def test_resampling_is_not_exact_and_the_check_can_fail():
    # The derived tolerance is tight enough to catch a Jacobian that is left out.
    cam = Pinhole.from_degrees(48, 40, vfov_deg=70, roll_deg=20, pitch_deg=10)

    class NoJacobian(Resize):
        def _field(self, field):
            out = super()._field(field)
            m = np.diag([field.width / self.width, field.height / self.height])
            up = np.einsum("ij,...j->...i", m, out.up)
            return pf.PerspectiveField(up, out.latitude, out.valid)

    pft.assert_equivariant(Resize(24, 40), cam)
    with pytest.raises(AssertionError, match="up is not equivariant"):
        pft.assert_equivariant(NoJacobian(24, 40), cam)


# -- laws ---------------------------------------------------------------------------------


@given(t=pft.transforms(width=20, height=14), data=st.data())
def test_inverse_undoes_points(t, data):
    xy = data.draw(st.lists(st.tuples(st.floats(0, 20), st.floats(0, 14)), min_size=1))
    xy = np.array(xy)
    back = t.inverse().points(t.points(xy))
    np.testing.assert_allclose(back, xy, rtol=0, atol=1e-9)
    product = t.inverse().matrix @ t.matrix
    np.testing.assert_allclose(product / product[2, 2], np.eye(3), atol=1e-12)
    assert t.inverse().output_size == (20, 14)


@given(t=pft.transforms(kinds=("crop", "hflip", "vflip", "rot90")), cam=any_camera(min_size=6))
def test_inverse_undoes_exact_transforms_on_fields(t, cam):
    t = t(cam.width, cam.height)
    field = pf.perspective_field(cam)
    back = t.inverse().field(t.field(field))
    inside = back.valid  # a crop's inverse only knows the kept box
    assert inside.any()
    # A crop's inverse is a whole-pixel Homography: values pass unchanged through its
    # float32 channels (1e-6 rad covers their rounding).
    pft.assert_fields_close(back, field, up_atol=1e-6, latitude_atol=1e-6, valid=inside)
    if not isinstance(t, Crop) and not (
        isinstance(t, Compose) and any(isinstance(s, Crop) for s in t.transforms)
    ):
        assert np.array_equal(back.valid, field.valid)
    pft.assert_fields_close(
        pf.perspective_field(t.inverse().camera(t.camera(cam))),
        field,
        up_atol=ANGLE,
        latitude_atol=ANGLE,
    )


@given(t=pft.transforms(kinds=("resize", "rotate", "homography")), cam=any_camera(min_size=6))
def test_inverse_undoes_resampling_within_tolerance(t, cam):
    t = t(cam.width, cam.height)
    # The round trip is itself a transform whose camera is the original one's equal.
    round_trip = Compose([t, t.inverse()])
    pft.assert_equivariant(round_trip, cam)
    pft.assert_fields_close(
        pf.perspective_field(round_trip.camera(cam)),
        pf.perspective_field(cam),
        up_atol=1e-8,
        latitude_atol=1e-8,
    )


@given(a=pft.transforms(width=16, height=12), data=st.data())
def test_compose_matrix_is_the_product(a, data):
    b = data.draw(pft.transforms(width=a.output_size[0], height=a.output_size[1]))
    composed = Compose([a, b])
    np.testing.assert_allclose(composed.matrix, b.matrix @ a.matrix, rtol=0, atol=1e-12)
    assert composed.output_size == b.output_size


def test_compose_binds_steps_in_order():
    t = Compose([Crop(40, 10, 320, 240), Resize(160, 120), HFlip()])
    expected = (
        np.array([[-1.0, 0, 160], [0, 1, 0], [0, 0, 1]])
        @ np.diag([0.5, 0.5, 1.0])
        @ np.array([[1.0, 0, -40], [0, 1, -10], [0, 0, 1]])
    )
    np.testing.assert_array_equal(t.matrix, expected)
    np.testing.assert_array_equal(t.points([[40.0, 10.0], [360.0, 250.0]]), [[160, 0], [0, 120]])
    unbound = Compose([HFlip(), Crop(0, 0, 4, 4)])
    with pytest.raises(InvalidInputError, match="input image size"):
        _ = unbound.matrix
    assert unbound.bind(8, 6).matrix[0, 2] == 8
    nested = Compose([Compose([HFlip(), VFlip()]), Rot90()])
    assert len(nested.transforms) == 3


@given(cam=any_camera())
def test_rot90_four_times_is_the_identity(cam):
    t = Compose([Rot90()] * 4)
    field = pf.perspective_field(cam)
    out = t.field(field)
    np.testing.assert_array_equal(out.valid, field.valid)
    np.testing.assert_array_equal(out.up, field.up)
    np.testing.assert_array_equal(out.latitude, field.latitude)
    np.testing.assert_array_equal(t.bind(cam.width, cam.height).matrix, np.eye(3))
    image = coordinate_image(cam.width, cam.height)
    np.testing.assert_array_equal(t.image(image), image)
    if not isinstance(cam, Equirectangular | Warped):
        pft.assert_cameras_close(t.camera(cam), cam, angle_atol=1e-12, pixel_atol=1e-12)
    pft.assert_fields_close(
        pf.perspective_field(t.camera(cam)), field, up_atol=ANGLE, latitude_atol=ANGLE
    )


@given(cam=any_camera(), flip=st.sampled_from([HFlip(), VFlip()]))
def test_flip_twice_is_the_identity(cam, flip):
    t = Compose([flip, flip])
    field = pf.perspective_field(cam)
    out = t.field(field)
    np.testing.assert_array_equal(out.up, field.up)
    np.testing.assert_array_equal(out.latitude, field.latitude)
    np.testing.assert_array_equal(t.bind(cam.width, cam.height).matrix, np.eye(3))
    twice = t.camera(cam)
    if isinstance(cam, Warped):
        np.testing.assert_allclose(twice.homography, cam.homography, atol=1e-12)
    else:
        pft.assert_cameras_close(twice, cam, angle_atol=1e-12, pixel_atol=1e-12)


@given(cam=any_camera(), data=st.data())
def test_crop_of_a_crop_is_one_crop(cam, data):
    a = data.draw(pft.crops(cam.width, cam.height))
    b = data.draw(pft.crops(a[2], a[3]))
    two = Compose([Crop(*a), Crop(*b)])
    one = Crop(a[0] + b[0], a[1] + b[1], b[2], b[3])
    field = pf.perspective_field(cam)
    pft.assert_fields_close(two.field(field), one.field(field), up_atol=0, latitude_atol=0)
    image = coordinate_image(cam.width, cam.height)
    np.testing.assert_array_equal(two.image(image), one.image(image))
    np.testing.assert_array_equal(two.bind(cam.width, cam.height).matrix, one.matrix)
    c2, c1 = two.camera(cam), one.camera(cam)
    if isinstance(cam, Warped):
        np.testing.assert_allclose(c2.homography, c1.homography, atol=1e-9)
    else:
        pft.assert_cameras_close(c2, c1)


def test_rot90_equals_rotate_by_a_quarter_turn_on_square_images():
    cam = Pinhole.from_degrees(32, 32, vfov_deg=70, roll_deg=12, pitch_deg=-8, cx=14.0, cy=17.5)
    a, b = Rot90(1).bind(32, 32), Rotate(math.pi / 2).bind(32, 32)
    np.testing.assert_allclose(a.matrix, b.matrix, atol=1e-12)
    pft.assert_cameras_close(a.camera(cam), b.camera(cam), angle_atol=1e-12, pixel_atol=1e-12)


def test_hflip_then_vflip_is_rot90_twice():
    cam = UnifiedSpherical.from_fov(24, 18, 2.0, xi=0.8, roll=0.3, pitch=0.2, cx=11.0)
    a, b = Compose([HFlip(), VFlip()]), Rot90(2)
    field = pf.perspective_field(cam)
    pft.assert_fields_close(a.field(field), b.field(field), up_atol=0, latitude_atol=0)
    pft.assert_cameras_close(a.camera(cam), b.camera(cam), angle_atol=1e-12)


# -- cameras: the table of DESIGN.md §4 ----------------------------------------------------


@given(t=pft.transforms(), cam=any_camera())
def test_camera_rules_agree_with_the_generic_warped_camera(t, cam):
    # Independent route: any transform's camera is, by definition, the input camera seen
    # through its matrix. The closed-form parameter updates must give the same field.
    t = t(cam.width, cam.height)
    generic = Warped(cam, t.matrix, *t.output_size)
    pft.assert_fields_close(
        pf.perspective_field(t.camera(cam)),
        pf.perspective_field(generic),
        up_atol=ANGLE,
        latitude_atol=ANGLE,
    )


def test_flip_cameras_follow_the_table():
    cam = Pinhole(40, 30, 35.0, 33.0, 18.0, 14.0, roll=0.4, pitch=0.1)
    h = HFlip().camera(cam)
    assert (h.cx, h.cy, h.roll, h.pitch) == (22.0, 14.0, -0.4, 0.1)
    v = VFlip().camera(cam)
    assert (v.cx, v.cy, v.pitch) == (18.0, 16.0, 0.1)
    assert v.roll == pytest.approx(math.pi - 0.4)
    # |roll| > π/2 is accepted; π − roll wraps into [-π, π].
    assert VFlip().camera(cam.replace(roll=-3.0)).roll == pytest.approx(math.pi + 3.0 - 2 * math.pi)
    pano = Equirectangular.panorama(64, 32, roll=0.2)
    assert HFlip().camera(pano).roll == -0.2
    assert isinstance(VFlip().camera(pano), Equirectangular)


def test_rot90_cameras_follow_the_table():
    cam = UnifiedSpherical(40, 30, 35.0, 33.0, 18.0, 14.0, 0.7, roll=0.4, pitch=0.1)
    r = Rot90(1).camera(cam)
    assert isinstance(r, UnifiedSpherical)
    assert (r.width, r.height, r.fx, r.fy, r.cx, r.cy, r.xi) == (
        30,
        40,
        33.0,
        35.0,
        14.0,
        22.0,
        0.7,
    )
    assert r.roll == pytest.approx(0.4 + math.pi / 2)
    assert Rot90(-1).camera(cam).roll == pytest.approx(0.4 - math.pi / 2)
    pano = Rot90(1).camera(Equirectangular.panorama(64, 32))
    assert isinstance(pano, Warped)
    assert (pano.width, pano.height) == (32, 64)


def test_resize_and_crop_cameras_keep_the_model():
    cam = Equirectangular(40, 30, 6.0, 7.0, 18.0, 14.0, roll=0.4, pitch=0.1)
    r = Resize(20, 60).camera(cam)
    assert isinstance(r, Equirectangular)
    assert (r.fx, r.fy, r.cx, r.cy) == (3.0, 14.0, 9.0, 28.0)
    c = Crop(5, 4, 10, 10).camera(cam)
    assert (c.width, c.height, c.cx, c.cy) == (10, 10, 13.0, 10.0)


def test_rotate_camera_is_a_pinhole_only_for_square_pixels():
    cam = Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=5, cx=21.0, cy=13.0)
    r = Rotate(0.3, (10.0, 12.0)).camera(cam)
    assert isinstance(r, Pinhole)
    assert r.roll == pytest.approx(cam.roll + 0.3)
    np.testing.assert_allclose(
        [r.cx, r.cy], Rotate(0.3, (10.0, 12.0)).points([[21.0, 13.0]])[0], atol=1e-12
    )
    assert isinstance(Rotate(0.3).camera(cam.replace(fx=cam.fx * 1.1)), Warped)
    assert isinstance(Rotate(0.3).camera(UnifiedSpherical.from_fov(40, 30, 1.0, xi=0.5)), Warped)


def test_warped_cameras_compose_their_homography():
    base = Pinhole.from_degrees(40, 30, vfov_deg=60)
    h = np.array([[1.0, 0.1, 2.0], [0.0, 1.1, -1.0], [1e-3, 0.0, 1.0]])
    warped = Warped(base, h, 40, 30)
    for t in (Crop(3, 2, 20, 20), HFlip(), Rot90(1), Resize(20, 15), Homography(h, 30, 30)):
        out = t.camera(warped)
        assert isinstance(out, Warped)
        assert out.base == base
        m = t.bind(40, 30).matrix @ h
        np.testing.assert_allclose(out.homography / out.homography[2, 2], m / m[2, 2])


def test_compose_example_of_the_issue():
    cam = Pinhole.from_degrees(400, 300, vfov_deg=60, roll_deg=7, pitch_deg=5)
    t = Compose([Crop(40, 10, 320, 240), Resize(160, 120), HFlip()])
    img = coordinate_image(400, 300, np.float32)
    img2, field2, cam2 = t.image(img), t.field(pf.perspective_field(cam)), t.camera(cam)
    assert img2.shape == (120, 160, 2)
    assert field2.shape == (120, 160)
    assert isinstance(cam2, Pinhole)
    assert cam2.roll == pytest.approx(-cam.roll)
    pft.assert_equivariant(t, cam)


# -- images: coordinate-encoding images land where .points says ---------------------------


ALIGNMENT_TRANSFORMS = [
    Crop(3, 2, 11, 9),
    HFlip(),
    VFlip(),
    Rot90(1),
    Rot90(2),
    Rot90(3),
    Resize(31, 7),
    Resize(9, 25),
    Rotate(0.7),
    Rotate(-2.0, (4.0, 3.0)),
    Homography([[1.1, 0.1, -2.0], [0.05, 0.9, 1.0], [0.004, -0.006, 1.0]], 22, 18),
    Compose([Crop(1, 1, 15, 12), Rotate(0.3), Resize(20, 20), HFlip()]),
]


@pytest.mark.parametrize("t", ALIGNMENT_TRANSFORMS, ids=lambda t: type(t).__name__)
def test_coordinate_image_lands_where_points_says(t):
    width, height = 18, 14
    t = t.bind(width, height)
    out = t.image(coordinate_image(width, height), border="constant", border_value=-1.0)
    w_out, h_out = t.output_size
    assert out.shape == (h_out, w_out, 2)
    # Each output pixel holds the source position it was taken from: mapped forward it
    # must give the output pixel's own centre.
    # Pixels whose whole source neighbourhood lies inside through every step are the
    # valid pixels of a transformed field: image, field and points agree there.
    field = t.field(pf.perspective_field(Pinhole.from_degrees(width, height, vfov_deg=50)))
    inside = field.valid
    assert inside.mean() > 0.25
    landed = t.points(out[inside])
    centres = pixel_centres(w_out, h_out)[inside]
    if t.exact:
        np.testing.assert_array_equal(landed, centres)
    else:
        # Compare in source pixels: OpenCV 4 quantises positions to 1/32 pixel (≤ 1/64
        # off per axis; OpenCV 5 does too for float64 images); cv2.resize is not
        # quantised. Composite steps add up.
        expected = t.inverse().points(centres)
        steps = len(t.transforms) if isinstance(t, Compose) else 1
        np.testing.assert_allclose(out[inside], expected, rtol=0, atol=steps / 32)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
@pytest.mark.parametrize("channels", [None, 1, 3, 4, 6])
@pytest.mark.parametrize("t", ALIGNMENT_TRANSFORMS[:1] + ALIGNMENT_TRANSFORMS[3:])
def test_images_keep_dtype_and_channels(t, dtype, channels):
    rng = np.random.default_rng(1)
    shape = (14, 18) if channels is None else (14, 18, channels)
    image = (rng.random(shape) * 200).astype(dtype)
    out = t.image(image, interpolation="nearest")
    assert out.dtype == dtype
    assert out.shape[2:] == image.shape[2:]
    assert out.shape[:2] == t.bind(18, 14).output_size[::-1]


def test_nearest_resize_of_an_index_image_picks_the_pixel_under_each_centre():
    image = np.arange(6, dtype=np.uint16)[None, :].repeat(2, 0)
    out = Resize(4, 2).image(image, interpolation="nearest")
    # Output centres 0.75, 2.25, 3.75, 5.25 (source pixels) lie in pixels 0, 2, 3, 5.
    np.testing.assert_array_equal(out[0], [0, 2, 3, 5])


def test_border_options_fill_outside_pixels():
    image = np.full((8, 8), 7, dtype=np.uint8)
    t = Homography(np.array([[1.0, 0, 4.0], [0, 1.0, 0], [0, 0, 1.0]]), 8, 8)
    assert (t.image(image, border_value=3)[:, :4] == 3).all()
    assert (t.image(image, border="replicate")[:, :4] == 7).all()
    rgb = np.zeros((8, 8, 3), dtype=np.uint8)
    assert (t.image(rgb, border_value=(1, 2, 3))[:, 0] == [1, 2, 3]).all()
    many = np.zeros((8, 8, 6), dtype=np.float32)
    out = Rotate(0.5).image(many, border_value=(1, 2, 3, 4, 5, 6))
    assert (out[0, 0] == [1, 2, 3, 4, 5, 6]).all()
    with pytest.raises(InvalidInputError, match="one per channel"):
        t.image(rgb, border_value=(1, 2))


# -- fields: dtype, batches, validity, an independent resampling route ---------------------


@pytest.mark.parametrize(
    "t",
    [
        Rotate(0.4),
        Resize(333, 150),
        Homography([[1.1, 0.1, -20.0], [0.05, 0.9, 10.0], [4e-4, -6e-4, 1.0]], 310, 190),
    ],
    ids=lambda t: type(t).__name__,
)
def test_large_fields_go_through_every_band(t):
    # 300 × 200 pixels: more than one band of the kernel (2**15 pixels).
    cam = UnifiedSpherical.from_fov(300, 200, 1.6, xi=0.6, roll=0.2, pitch=0.3)
    pft.assert_equivariant(t, cam)
    out = t.field(pf.perspective_field(cam))
    assert out.valid.mean() > 0.5


@pytest.mark.parametrize("t", ALIGNMENT_TRANSFORMS, ids=lambda t: type(t).__name__)
def test_float32_fields_stay_float32_and_agree_with_float64(t):
    cam = Pinhole.from_degrees(18, 14, vfov_deg=60, roll_deg=10, pitch_deg=5)
    f64 = pf.perspective_field(cam)
    out64 = t.field(f64)
    out32 = t.field(f64.astype(np.float32))
    assert out32.dtype == np.float32
    assert out64.dtype == np.float64
    # Validity can differ only by float32 rounding at the thresholds.
    both = out32.valid & out64.valid
    assert (out32.valid != out64.valid).mean() < 0.02
    pft.assert_fields_close(out32, out64, up_atol=1e-5, latitude_atol=1e-5, valid=both)


def test_batched_fields_transform_like_each_field():
    cams = [Pinhole.from_degrees(18, 14, vfov_deg=v, pitch_deg=5) for v in (40, 70)]
    fields = [pf.perspective_field(c) for c in cams]
    batch = pf.PerspectiveField(
        np.stack([f.up for f in fields]), np.stack([f.latitude for f in fields])
    )
    for t in ALIGNMENT_TRANSFORMS:
        out = t.field(batch)
        for i, f in enumerate(fields):
            pft.assert_fields_close(out[i], t.field(f), up_atol=1e-15, latitude_atol=1e-15)


def test_homography_field_matches_an_independent_bilinear_route():
    # scipy's map_coordinates (exact bilinear in float64) and a Jacobian from central
    # differences of the map; ours quantises positions to 1/32 pixel, so the two agree to
    # |∇f|/64 per axis (≤ 0.02 rad here).
    from scipy.ndimage import map_coordinates

    cam = Pinhole.from_degrees(40, 30, vfov_deg=70, roll_deg=15, pitch_deg=20)
    field = pf.perspective_field(cam)
    m = np.array([[1.1, 0.1, -2.0], [0.05, 0.9, 1.0], [0.004, -0.006, 1.0]])
    t = Homography(m, 36, 28)
    out = t.field(field)
    p = pixel_centres(36, 28)
    q = Homography(np.linalg.inv(m), 40, 30).points(p)
    coords = [q[..., 1] - 0.5, q[..., 0] - 0.5]
    lat = map_coordinates(field.latitude, coords, order=1)
    ux = map_coordinates(field.up[..., 0], coords, order=1)
    uy = map_coordinates(field.up[..., 1], coords, order=1)
    e = 1e-6
    fwd = Homography(m, 36, 28)
    jx = (fwd.points(q + np.array([e, 0])) - fwd.points(q - np.array([e, 0]))) / (2 * e)
    jy = (fwd.points(q + np.array([0, e])) - fwd.points(q - np.array([0, e]))) / (2 * e)
    up = jx * ux[..., None] + jy * uy[..., None]
    ok = out.valid
    reference = pf.PerspectiveField(
        np.where(ok[..., None], up, np.nan), np.where(ok, lat, np.nan), ok
    )
    assert ok.mean() > 0.6
    gradient = np.radians(70) / 30  # rad per pixel, roughly, for this camera
    pft.assert_fields_close(
        out, reference, up_atol=4 * gradient / 64, latitude_atol=2 * gradient / 64, valid=ok
    )


def test_resize_field_is_not_quantised():
    # cv2.resize interpolates at exact positions: a linear function is reproduced.
    lat = np.linspace(-0.5, 0.5, 20)[None, :].repeat(10, 0)
    up = np.zeros((10, 20, 2))
    up[..., 1] = -1
    out = Resize(13, 10).field(pf.PerspectiveField(up, lat))
    x = (np.arange(13) + 0.5) * 20 / 13 - 0.5
    expected = np.interp(x, np.arange(20), lat[0])
    valid = out.valid[0]
    assert valid.all()  # source centres (j + 0.5)·20/13 lie in [0.77, 19.2] px
    # float32 channels: 1e-7 rad.
    np.testing.assert_allclose(out.latitude[0], expected, atol=1e-7)
    # Upscaling: the first output centre maps to source x = 0.25 < 0.5 px, outside the
    # centres of the source pixels: invalid.
    up2 = Resize(40, 10).field(pf.PerspectiveField(up, lat)).valid[0]
    assert not up2[0]
    assert not up2[-1]
    assert up2[1:-1].all()


def test_invalid_source_pixels_invalidate_their_neighbourhood():
    cam = Pinhole.from_degrees(20, 16, vfov_deg=60)
    field = pf.perspective_field(cam)
    valid = field.valid.copy()
    valid[8, 10] = False
    holed = pf.PerspectiveField(field.up, field.latitude, valid)
    out = Rotate(0.2).field(holed)
    assert out.valid.sum() < Rotate(0.2).field(field).valid.sum()
    assert not np.isnan(out.latitude[out.valid]).any()
    assert np.isnan(out.latitude[~out.valid]).all()
    # A shift by whole pixels moves values without interpolation.
    shifted = Homography(np.array([[1.0, 0, 2], [0, 1, 1], [0, 0, 1]]), 20, 16).field(holed)
    assert not shifted.valid[9, 12]
    kept = shifted.valid[1:, 2:]
    np.testing.assert_allclose(
        shifted.latitude[1:, 2:][kept], holed.latitude[:-1, :-2][kept], rtol=1e-7
    )


def test_points_beyond_the_horizon_are_nan_and_dtype_follows():
    t = Homography(np.array([[1.0, 0, 0], [0, 1, 0], [0.1, 0, 1]]), 10, 10)
    out = t.points(np.array([[1.0, 1.0], [-20.0, 1.0]], dtype=np.float32))
    assert out.dtype == np.float32
    assert np.isfinite(out[0]).all()
    assert np.isnan(out[1]).all()
    assert Crop(1, 2, 3, 4).points([[1, 2]]).dtype == np.float64


# -- the paper's perturbations --------------------------------------------------------------


@given(seed=st.integers(0, 2**32 - 1), width=st.integers(4, 400), height=st.integers(4, 400))
def test_random_crop_is_a_quarter_square_resized_back(seed, width, height):
    t = random_crop(np.random.default_rng(seed), width, height)
    crop, resize = t.transforms
    assert resize.output_size == (width, height)
    assert crop.width == crop.height
    side = min(round(math.sqrt(width * height / 4)), width, height)
    assert crop.width == max(1, side)
    assert 0 <= crop.x0 <= width - crop.width
    assert 0 <= crop.y0 <= height - crop.height
    assert t.output_size == (width, height)
    assert t.input_size == (width, height)
    again = random_crop(np.random.default_rng(seed), width, height)
    np.testing.assert_array_equal(again.matrix, t.matrix)


@given(seed=st.integers(0, 2**32 - 1), width=st.integers(4, 400), height=st.integers(4, 400))
def test_random_perspective_maps_a_jittered_quad_onto_the_image(seed, width, height):
    t = random_perspective(np.random.default_rng(seed), width, height, scale=(0.1, 0.2))
    assert t.output_size == (width, height)
    assert t.input_size == (width, height)
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=float)
    quad = t.inverse().points(corners)
    jitter = np.abs(quad - np.array([[0, 0], [1, 0], [1, 1], [0, 1]]) * [width, height])
    assert (jitter <= 0.32 * np.array([width, height]) + 1e-6).all()
    again = random_perspective(np.random.default_rng(seed), width, height)
    np.testing.assert_array_equal(again.matrix, t.matrix)


def test_random_perspective_with_zero_scale_is_the_identity():
    t = random_perspective(np.random.default_rng(0), 30, 20, scale=(0.0, 0.0))
    np.testing.assert_allclose(t.matrix, np.eye(3), atol=1e-12)


# -- bad input --------------------------------------------------------------------------------


def test_bad_input_raises_clear_errors():
    cam = Pinhole.from_degrees(20, 10, vfov_deg=60)
    with pytest.raises(InvalidInputError, match="inside the 20×10 image"):
        Crop(15, 0, 10, 5).camera(cam)
    with pytest.raises(InvalidInputError, match=r"x0 must lie in \[0, 32766\]"):
        Crop(-1, 0, 4, 4)
    with pytest.raises(InvalidInputError, match=r"width must lie in \[1, 32766\]"):
        Crop(0, 0, 0, 4)
    with pytest.raises(InvalidInputError, match="whole number"):
        Crop(0.5, 0, 4, 4)
    with pytest.raises(InvalidInputError, match="height must be a whole number of pixels"):
        Resize(4, -2)
    with pytest.raises(InvalidInputError, match="invertible"):
        Homography(np.ones((3, 3)), 4, 4)
    with pytest.raises(InvalidInputError, match=r"shape \(3, 3\)"):
        Homography(np.eye(2), 4, 4)
    with pytest.raises(InvalidInputError, match=r"shape \(H, W\) or \(H, W, C\)"):
        HFlip().image(np.zeros((2, 4, 4, 3)))
    with pytest.raises(InvalidInputError, match=r"H, W > 0"):
        HFlip().image(np.zeros((0, 4)))
    with pytest.raises(InvalidTypeError, match="uint8, uint16, float32 or float64"):
        HFlip().image(np.zeros((4, 4), dtype=bool))
    with pytest.raises(InvalidTypeError, match="numpy array"):
        HFlip().image([[1, 2]])
    with pytest.raises(InvalidTypeError, match="PerspectiveField"):
        HFlip().field(np.zeros((4, 4, 2)))
    with pytest.raises(InvalidTypeError, match="pfields camera"):
        HFlip().camera("pinhole")
    with pytest.raises(InvalidInputError, match="bound to input size 8×8"):
        HFlip().bind(8, 8).camera(cam)
    with pytest.raises(InvalidInputError, match="bind"):
        _ = HFlip().matrix
    with pytest.raises(InvalidInputError, match="bind"):
        Resize(3, 3).inverse()
    with pytest.raises(InvalidInputError, match="integer"):
        Rot90(1.5)
    with pytest.raises(InvalidInputError, match="angle must be finite"):
        Rotate(float("nan"))
    with pytest.raises(InvalidInputError, match="interpolation must be one of"):
        HFlip().image(np.zeros((4, 4)), interpolation="bilinear")
    with pytest.raises(InvalidInputError, match="border must be one of"):
        HFlip().image(np.zeros((4, 4)), border="zero")
    with pytest.raises(InvalidInputError, match="only available for Resize"):
        Rotate(0.1).image(np.zeros((4, 4)), interpolation="area")
    with pytest.raises(InvalidTypeError, match=r"numpy\.random\.Generator"):
        random_crop("0", 10, 10)
    with pytest.raises(InvalidInputError, match="scale must satisfy"):
        random_perspective(np.random.default_rng(), 10, 10, scale=(0.2, 0.1))
    with pytest.raises(InvalidInputError, match="width must be a whole number of pixels"):
        random_perspective(np.random.default_rng(), 0, 10)
    with pytest.raises(InvalidTypeError, match="sequence of transforms"):
        Compose(HFlip())
    with pytest.raises(InvalidInputError, match="invertible"):
        pf.transforms.resample_field(pf.perspective_field(cam), np.zeros((3, 3)), (4, 4))
    with pytest.raises(InvalidInputError, match=r"size \(width, height\) must be"):
        pf.transforms.resample_field(pf.perspective_field(cam), np.eye(3), 4)
    with pytest.raises(InvalidInputError, match=r"xy must have shape \(\.\.\., 2\)"):
        Crop(0, 0, 2, 2).points([1.0, 2.0, 3.0])
