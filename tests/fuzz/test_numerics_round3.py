"""Reliability round 3 (issue 26), numerics and interop: each class of escape, tested as a class.

- sizes: every public function that allocates from size arguments refuses before allocating
  what the limits forbid (``MAX_PIXELS`` for grids of points, ``MAX_SIZE`` a side for
  pictures), checked with ``tracemalloc``;
- fills: a fill value is refused unless the image's dtype represents it;
- non-finite panoramas: a pixel is valid only if it holds a finite value;
- panoramas that are not 2:1 warn;
- NumPy masked arrays are refused at the one conversion every array argument goes through;
- gravity conversions take exactly the orientations every camera takes.
"""

from __future__ import annotations

import math
import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields.cameras import MODELS, IntrinsicCamera
from pfields.interop import geocalib, perspective2d
from pfields.limits import MAX_PIXELS, MAX_SIZE

#: A refusal may allocate this much at most (messages, the small input arrays).
REFUSAL_BYTES = 16 * 2**20


def _refused_cheaply(call, match: str) -> None:
    """``call()`` raises a pfields error matching ``match`` and allocates < 16 MiB doing so."""
    tracemalloc.start()
    try:
        with pytest.raises(pf.InvalidInputError, match=match):
            call()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < REFUSAL_BYTES, peak


# -- sizes -----------------------------------------------------------------------------------


SMALL = np.zeros((4, 6, 3), np.uint8)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: perspective2d.latitude_grid(32766, 32766), "MAX_PIXELS"),
        (lambda: perspective2d.latitude_grid(16385, 16384), "MAX_PIXELS"),
        (lambda: pf.viz.with_legend(SMALL, SMALL, gap=10**9), "MAX_SIZE"),
        (lambda: pf.viz.with_legend(SMALL, SMALL, gap=MAX_SIZE - 11), "MAX_SIZE"),
        (lambda: pf.viz.contact_sheet([SMALL], gap=10**9), "MAX_SIZE"),
        (lambda: pf.viz.latitude_legend(300, font_scale=1e4), "MAX_SIZE|height must be"),
        (lambda: pf.viz.error_legend(300, 1.0, title="x" * 10**5), "MAX_SIZE"),
        (lambda: pf.viz.error_legend(300, 1.0, ticks=[0.5] * 3, font_scale=600.0), "."),
    ],
)
def test_sizes_beyond_the_limits_are_refused_before_allocating(call, match):
    _refused_cheaply(call, match)


def test_sizes_at_the_limits_are_accepted():
    """One pixel inside: the same functions work (small in the other direction)."""
    grid = perspective2d.latitude_grid(MAX_SIZE, 1)
    assert grid.shape == (1, MAX_SIZE, 2)
    assert grid[0, -1, 0] == MAX_SIZE
    assert grid[0, 0, 0] == 0
    assert perspective2d.latitude_grid(MAX_PIXELS // MAX_SIZE, 1).shape[1] == 8192
    out = pf.viz.with_legend(SMALL, SMALL, gap=MAX_SIZE - 12)
    assert out.shape == (4, MAX_SIZE, 3)
    np.testing.assert_array_equal(out[:, :6], SMALL)
    np.testing.assert_array_equal(out[:, -6:], SMALL)
    assert (out[:, 6:-6] == 255).all()


# -- fills -----------------------------------------------------------------------------------


CAM = pf.Pinhole.from_degrees(16, 12, vfov_deg=60)
FISH = pf.KannalaBrandt.from_degrees(16, 12, vfov_deg=200)  # pixels beyond the image circle


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@given(data=st.data())
@fuzz(ci=10, deep=300)
def test_a_fill_the_dtype_cannot_hold_is_refused(dtype, data):
    """render, reproject and RenderMaps.apply: the value written is the value asked for."""
    top = float(np.finfo(dtype).max)
    beyond = [math.inf, -math.inf]  # float64 holds every finite float
    if dtype == np.float32:
        beyond += [1e300, -1e300, 3.5e38]
    value = data.draw(
        st.one_of(
            st.sampled_from(beyond),
            st.floats(min_value=top, exclude_min=True)
            | st.floats(max_value=-top, exclude_max=True),
        )
    )
    assume(not math.isnan(value))
    image = np.zeros((12, 16), dtype)
    pano = np.zeros((8, 16), dtype)
    for call in (
        lambda: pf.reproject(image, CAM, FISH, fill=value),
        lambda: pf.render(pano, FISH, fill=value),
        lambda: pf.reproject_maps(CAM, FISH).apply(image, fill=value),
    ):
        with pytest.raises(pf.InvalidInputError, match="fill must be"):
            call()


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.uint8, np.uint16])
def test_the_largest_representable_fill_is_written_exactly(dtype):
    top = float(np.finfo(dtype).max) if np.dtype(dtype).kind == "f" else np.iinfo(dtype).max
    image = np.zeros((12, 16), dtype)
    view = pf.reproject(image, CAM, FISH, fill=top)
    assert (~view.valid).any()
    assert view.valid.any()
    assert (view.image[~view.valid] == np.array(top, dtype)).all()
    assert (view.image[view.valid] == 0).all()


# -- non-finite panoramas --------------------------------------------------------------------


@pytest.mark.parametrize("interpolation", ["nearest", "linear", "cubic"])
@given(data=st.data())
@fuzz(ci=8, deep=300)
def test_non_finite_samples_make_invalid_pixels(interpolation, data):
    """A view is valid exactly where it holds a finite value, and there it is the value the
    panorama with its bad samples zeroed gives (so no valid pixel depends on a bad one)."""
    dtype = data.draw(st.sampled_from([np.float32, np.float64]))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    channels = data.draw(st.sampled_from([(), (1,), (3,), (5,)]))
    pano = rng.random((16, 32, *channels)).astype(dtype)
    bad = rng.random(pano.shape) < data.draw(st.sampled_from([0.0, 0.001, 0.02, 0.3, 1.0]))
    pano[bad] = rng.choice([np.nan, np.inf, -np.inf], size=int(bad.sum()))
    camera = data.draw(st.sampled_from([CAM, FISH, pf.Equirectangular.panorama(24, 12)]))
    fill = data.draw(st.sampled_from([None, 0.25, -7.0]))
    yaw = data.draw(st.floats(-4.0, 4.0))
    view = pf.render(pano, camera, yaw=yaw, interpolation=interpolation, fill=fill)
    clean = pf.render(np.where(bad, 0, pano), camera, yaw=yaw, interpolation=interpolation)
    pixels = view.image.reshape(*view.valid.shape, -1)
    assert np.isfinite(pixels[view.valid]).all()
    assert not (view.valid & ~clean.valid).any()
    np.testing.assert_array_equal(pixels[view.valid], clean.image.reshape(pixels.shape)[view.valid])
    expected = np.nan if fill is None else fill
    np.testing.assert_array_equal(pixels[~view.valid], np.full_like(pixels[~view.valid], expected))
    if not bad.any():
        np.testing.assert_array_equal(view.valid, clean.valid)


def test_a_nan_source_image_gives_invalid_reprojected_pixels():
    image = np.ones((12, 16, 3), np.float32)
    image[4:8, 6:10] = np.nan
    view = pf.reproject(image, CAM, CAM)
    assert not view.valid[4:8, 6:10].any()
    assert view.valid[0].all()
    assert np.isnan(view.image[~view.valid]).all()


# -- panoramas that are not 2:1 ----------------------------------------------------------------


@pytest.mark.parametrize(("height", "width"), [(8, 17), (8, 15), (8, 8), (16, 64), (5, 2)])
def test_a_panorama_that_is_not_two_to_one_warns(height, width):
    pano = np.zeros((height, width), np.uint8)
    with pytest.warns(UserWarning, match=rf"{width}×{height} pixels, not 2:1") as record:
        pf.render(pano, CAM)
    assert len(record) == 1
    assert record[0].filename == __file__
    with pytest.warns(UserWarning, match="not 2:1"):
        pf.render_maps(CAM, (height, width))


@pytest.mark.parametrize("height", [4, 5, 8, 1000])
def test_a_two_to_one_panorama_does_not_warn(height):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf.render_maps(CAM, (height, 2 * height))


# -- masked arrays ---------------------------------------------------------------------------


def _one_of_each_model() -> list[pf.Camera]:
    out: list[pf.Camera] = []
    for _name, cls in sorted(MODELS.items()):
        if issubclass(cls, IntrinsicCamera):
            out.append(cls.from_fov(16, 12, 1.0, roll=0.2, pitch=-0.1))
        else:
            out.append(pf.Warped(CAM, np.diag([1.0, 1.0, 1.0]), 16, 12))
    assert {c.model for c in out} == set(MODELS)
    return out


@pytest.mark.parametrize("camera", _one_of_each_model(), ids=lambda c: c.model)
@pytest.mark.parametrize("masked", [[True, False], [False, False], False])
def test_masked_arrays_are_refused_by_every_model(camera, masked):
    """NumPy's masked arithmetic carried the mask through the kernels: another answer."""
    xy = np.ma.masked_array(
        [[1.0, 2.0], [5.0, 6.0]], mask=np.broadcast_to(np.array(masked)[..., None], (2, 2))
    )
    rays = np.ma.masked_array([[0.1, 0.2, 1.0], [0.0, 0.0, 1.0]], mask=False)
    for call, name in (
        (lambda: camera.unproject(xy), "xy"),
        (lambda: pf.perspective_at(camera, xy), "xy"),
        (lambda: camera.project(rays), "points_3d"),
    ):
        with pytest.raises(pf.InvalidTypeError, match=rf"^{name} must be a plain array.*masked"):
            call()


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")
@pytest.mark.parametrize("camera", _one_of_each_model(), ids=lambda c: c.model)
def test_other_array_subclasses_give_the_plain_arrays_answer(camera):
    """np.matrix indexes and multiplies differently: read as its data."""
    xy = np.array([[1.0, 2.0], [5.0, 6.0], [15.0, 11.0]])
    rays, valid = camera.unproject(xy)
    got_rays, got_valid = camera.unproject(np.asmatrix(xy))
    assert type(got_rays) is np.ndarray
    np.testing.assert_array_equal(got_rays, rays)
    np.testing.assert_array_equal(got_valid, valid)
    pixels, ok = camera.project(np.asmatrix(np.where(valid[:, None], rays, 1.0)))
    assert type(pixels) is np.ndarray
    assert pixels.shape == (3, 2)
    np.testing.assert_allclose(pixels[ok & valid], xy[ok & valid], atol=1e-6)


# -- gravity conversions ---------------------------------------------------------------------


def _outcome(call):
    try:
        call()
    except pf.PFieldsError as error:
        return type(error)
    return None


ANGLES = [
    0.0,
    1.5,
    -1.5707963267948966,
    1.5707963267948966,
    1.5707963267948968,
    3.0,
    6.28,
    2 * math.pi,
    6.3,
    10.0,
    -10.0,
    1e300,
    -1e300,
    math.inf,
    math.nan,
    5e-324,
]


@given(
    roll=st.one_of(st.sampled_from(ANGLES), st.floats()),
    pitch=st.one_of(st.sampled_from(ANGLES), st.floats()),
)
@fuzz(ci=60, deep=3000)
def test_gravity_conversions_take_the_cameras_orientations(roll, pitch):
    """up_direction and GeoCalib's gravity accept and refuse exactly what a camera does."""
    camera = _outcome(lambda: pf.Pinhole(8, 6, 5.0, 5.0, 4.0, 3.0, roll=roll, pitch=pitch))
    assert _outcome(lambda: pf.up_direction(roll, pitch)) is camera
    assert _outcome(lambda: geocalib.gravity_from_roll_pitch(roll, pitch)) is camera
    vector = [8, 6, 5.0, 5.0, 3.5, 2.5]
    assert _outcome(lambda: geocalib.camera_from_vector(vector, roll=roll, pitch=pitch)) is camera
    if camera is None:
        up = pf.up_direction(roll, pitch)
        np.testing.assert_array_equal(
            up, pf.Pinhole(8, 6, 5, 5, 4, 3, roll=roll, pitch=pitch).up_direction
        )
        assert abs(float(np.linalg.norm(up)) - 1.0) < 1e-15


@pytest.mark.parametrize(
    "call",
    [
        lambda im: pf.render(im, CAM),
        lambda im: pf.reproject(im[:12, :16], CAM, FISH),
        lambda im: pf.transforms.Resize(4, 2).image(im),
        lambda im: pf.viz.draw_field(im[:12, :16], pf.perspective_field(CAM)),
    ],
    ids=["render", "reproject", "transform", "draw_field"],
)
def test_masked_images_are_refused(call):
    """OpenCV reads a masked array's data and ignores its mask: refused, not half-used."""
    image = np.ma.masked_array(np.zeros((16, 32, 3), np.uint8), mask=False)
    with pytest.raises(pf.InvalidTypeError, match="masked"):
        call(image)
