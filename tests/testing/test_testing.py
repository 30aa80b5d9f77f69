"""Tests of pfields.testing: strategies make valid objects and shrink; assertions explain."""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import find, given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.cameras import Pinhole, UnifiedSpherical
from pfields.errors import InvalidInputError
from pfields.transforms import Compose, Crop, HFlip, Homography, Resize, Rot90, Rotate, Transform

# -- the two examples of issue 9, as users would write them --------------------------------


class my_pipeline:
    """A user's augmentation code: crops an image and its field with NumPy slicing."""

    @staticmethod
    def crop(image, field, box):
        x0, y0, w, h = box
        return image[y0 : y0 + h, x0 : x0 + w], field[y0 : y0 + h, x0 : x0 + w]


def render_something(cam):
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    return np.stack([xs, ys], axis=-1)


@given(cam=pft.cameras(models=("pinhole", "unified"), max_size=64), data=st.data())
def test_my_augmentation_keeps_fields_consistent(cam, data):
    box = data.draw(pft.crops(cam.width, cam.height))
    image, field = my_pipeline.crop(render_something(cam), pf.perspective_field(cam), box)
    pft.assert_fields_close(
        field,
        pf.perspective_field(pf.transforms.Crop(*box).camera(cam)),
        up_atol=1e-9,
        latitude_atol=1e-9,
    )
    assert image.shape[:2] == field.shape


@given(t=pft.transforms(kinds=("crop", "hflip", "homography")), cam=pft.cameras())
def test_equivariance(t, cam):
    pft.assert_equivariant(t, cam)


# -- strategies produce only valid objects ---------------------------------------------------


@settings(max_examples=150)
@given(cam=pft.cameras())
def test_cameras_are_valid_and_render(cam):
    field = pf.perspective_field(cam)
    assert field.shape == (cam.height, cam.width)
    assert 2 <= cam.width <= 48
    assert 2 <= cam.height <= 48
    assert abs(cam.roll) <= math.pi
    if isinstance(cam, pf.Equirectangular):
        # At most 360° of longitude.
        assert cam.width / cam.fx <= 2 * math.pi * (1 + 1e-9)
        assert cam.cx - math.pi * cam.fx <= 1e-9
        assert cam.cx + math.pi * cam.fx >= cam.width - 1e-9


@settings(max_examples=150)
@given(data=st.data(), width=st.integers(1, 60), height=st.integers(1, 60))
def test_crops_lie_inside_the_image(data, width, height):
    min_size = data.draw(st.integers(1, min(width, height)))
    x0, y0, w, h = data.draw(pft.crops(width, height, min_size=min_size))
    assert x0 >= 0
    assert y0 >= 0
    assert min_size <= w
    assert min_size <= h
    assert x0 + w <= width
    assert y0 + h <= height
    Crop(x0, y0, w, h).bind(width, height)


@settings(max_examples=150)
@given(data=st.data(), width=st.integers(1, 60), height=st.integers(1, 60))
def test_homographies_keep_orientation_over_the_image(data, width, height):
    strength = data.draw(st.floats(0.0, 0.25))
    h = data.draw(pft.homographies(width, height, strength=strength))
    t = Homography(h, width, height)
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=float)
    moved = t.points(corners)
    offsets = (moved - corners) / [width, height]
    assert np.abs(offsets).max() <= strength + 1e-9
    # The Jacobian determinant keeps its sign over the image (w > 0 and orientation).
    xs, ys = np.meshgrid(np.linspace(0, width, 7), np.linspace(0, height, 7))
    w = h[2, 0] * xs + h[2, 1] * ys + h[2, 2]
    assert (w * np.sign(w[0, 0]) > 0).all()
    assert np.linalg.det(h) * np.sign(w[0, 0]) ** 3 > 0


@settings(max_examples=100)
@given(factory=pft.transforms(), cam=pft.cameras(max_size=24))
def test_transform_factories_build_valid_transforms(factory, cam):
    assert isinstance(factory, pft.TransformFactory)
    t = factory(cam.width, cam.height)
    assert isinstance(t, Transform)
    assert t.input_size == (cam.width, cam.height)
    assert t.exact == factory.exact
    field = t.field(pf.perspective_field(cam))
    image = t.image(np.zeros((cam.height, cam.width, 3), np.uint8))
    out = t.camera(cam)
    assert field.shape == image.shape[:2] == (out.height, out.width) == t.output_size[::-1]
    assert eval(repr(factory), {"TransformFactory": pft.TransformFactory}) == factory


@given(t=pft.transforms(width=13, height=9))
def test_sized_transforms_are_bound(t):
    assert isinstance(t, Transform)
    assert t.input_size == (13, 9)
    assert t.matrix.shape == (3, 3)


@settings(max_examples=50)
@given(field=pft.fields(pft.cameras(max_size=16), noise_deg=1.0, invalid_fraction=0.2))
def test_fields_are_valid(field):
    assert np.isnan(field.latitude[~field.valid]).all()
    assert np.isfinite(field.up[field.valid]).all()
    np.testing.assert_allclose(np.linalg.norm(field.up[field.valid], axis=-1), 1.0)


# -- shrinking reaches the documented simplest examples -----------------------------------


def test_crops_shrink_to_the_whole_image():
    assert find(pft.crops(17, 9), lambda box: True) == (0, 0, 17, 9)
    # Asking for a smaller box shrinks to the largest such box at the origin.
    assert find(pft.crops(17, 9), lambda box: box[2] < 17) == (0, 0, 16, 9)


def test_homographies_shrink_to_the_identity():
    np.testing.assert_array_equal(find(pft.homographies(20, 10), lambda h: True), np.eye(3))


def test_cameras_shrink_to_a_small_level_centred_pinhole():
    # vfov shrinks to hypothesis' simplest float in [20°, 120°]: 1 radian.
    cam = find(pft.cameras(), lambda c: True)
    assert cam == Pinhole.from_fov(2, 2, 1.0)
    cam = find(pft.cameras(models=("unified",), min_size=5), lambda c: True)
    assert isinstance(cam, UnifiedSpherical)
    assert (cam.width, cam.height, cam.roll, cam.pitch, cam.xi) == (5, 5, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kinds", "expected"),
    [
        (("crop",), Crop(0, 0, 12, 8)),
        (("hflip", "crop"), HFlip()),
        (("rot90",), Rot90(0)),
        (("resize",), Resize(12, 8)),
        (("rotate",), Rotate(0.0)),
        (("homography",), Homography(np.eye(3), 12, 8)),
    ],
)
def test_transforms_shrink_to_the_identity_of_the_first_kind(kinds, expected):
    factory = find(pft.transforms(kinds=kinds), lambda f: True)
    assert factory(12, 8) == expected.bind(12, 8)


def test_compositions_can_be_two_steps_starting_with_the_first_kind():
    # Which composition hypothesis' shrinker reaches is its own business (it changed in
    # hypothesis 6.177); the strategy's contract is that compositions have 2 to max_steps
    # steps of the listed kinds, and that the simplest one it documents can be drawn.
    factory = find(
        pft.transforms(kinds=("compose",)),
        lambda f: len(f.steps) == 2 and f.steps[0][0] == "crop",
    )
    assert isinstance(factory(12, 8), Compose)


@settings(max_examples=30)
@given(factory=pft.transforms(kinds=("crop", "hflip", "compose"), max_steps=3))
def test_compositions_have_two_to_max_steps_of_the_listed_kinds(factory):
    if len(factory.steps) > 1:
        assert 2 <= len(factory.steps) <= 3
        assert isinstance(factory(12, 8), Compose)
    assert {kind for kind, _ in factory.steps} <= {"crop", "hflip"}


def test_failing_property_finds_a_counterexample():
    # A property that fails for some transform is reported with one that really fails
    # it (not with what the shrinker reaches: that is hypothesis' own business).
    def moves_centre(f):
        t = f(12, 8)
        return not np.allclose(t.points([[6.5, 4.5]]), [[6.5, 4.5]])

    factory = find(pft.transforms(), moves_centre)
    assert moves_centre(factory)
    assert 1 <= len(factory.steps) <= 3


# -- assertions pass on equal inputs and explain failures -----------------------------------


def _field(cam=None):
    cam = cam or Pinhole.from_degrees(12, 10, vfov_deg=60, roll_deg=5, pitch_deg=10)
    return pf.perspective_field(cam)


def test_assert_fields_close_passes_on_equal_and_names_the_worst_pixel():
    f = _field()
    pft.assert_fields_close(f, f, up_atol=0, latitude_atol=0)
    latitude = f.latitude.copy()
    latitude[3, 7] += math.radians(2.0)
    latitude[1, 1] += math.radians(0.5)
    g = pf.PerspectiveField(f.up, latitude)
    with pytest.raises(AssertionError, match=re.escape("up to 2° (0.0349 rad) at pixel (3, 7)")):
        pft.assert_fields_close(g, f, up_atol=1e-9, latitude_atol=1e-3)
    angle = math.radians(3.0)
    c, s = math.cos(angle), math.sin(angle)
    up = f.up.copy()
    up[5, 2] = [c * up[5, 2, 0] - s * up[5, 2, 1], s * up[5, 2, 0] + c * up[5, 2, 1]]
    with pytest.raises(AssertionError, match=r"up differs by up to 3° .* at pixel \(5, 2\)"):
        pft.assert_fields_close(
            pf.PerspectiveField(up, f.latitude), f, up_atol=1e-3, latitude_atol=0
        )
    valid = f.valid.copy()
    valid[0, 4] = False
    masked = pf.PerspectiveField(f.up, f.latitude, valid)
    with pytest.raises(AssertionError, match=r"validity masks differ .* at \(0, 4\)"):
        pft.assert_fields_close(masked, f, up_atol=0, latitude_atol=0)


def test_assert_cameras_close_passes_on_equal_and_names_the_parameter():
    cam = Pinhole.from_degrees(12, 10, vfov_deg=60, roll_deg=5)
    pft.assert_cameras_close(cam, cam)
    with pytest.raises(AssertionError, match="roll differs"):
        pft.assert_cameras_close(cam.replace(roll=cam.roll + 1e-6), cam)
    with pytest.raises(AssertionError, match="cx differs"):
        pft.assert_cameras_close(cam.replace(cx=cam.cx + 1e-3), cam)
    with pytest.raises(AssertionError, match="models differ"):
        pft.assert_cameras_close(cam, pf.Equirectangular.panorama(12, 10))


class _FlipWithoutVectors(HFlip):
    """A broken flip: mirrors the arrays but forgets ``ux → −ux``."""

    def _field(self, field):
        return pf.PerspectiveField(field.up[:, ::-1], field.latitude[:, ::-1], field.valid[:, ::-1])


def test_assert_equivariant_passes_and_names_the_worst_pixel_and_error():
    cam = Pinhole.from_degrees(12, 10, vfov_deg=60, roll_deg=20, pitch_deg=10)
    pft.assert_equivariant(HFlip(), cam)
    pft.assert_equivariant(Rotate(0.3), cam)
    pft.assert_equivariant(find(pft.transforms(kinds=("rotate",)), lambda f: True), cam)
    broken = _FlipWithoutVectors()
    good = HFlip().field(pf.perspective_field(cam))
    bad = broken.field(pf.perspective_field(cam))
    cross = bad.up[..., 0] * good.up[..., 1] - bad.up[..., 1] * good.up[..., 0]
    error = np.abs(np.arctan2(cross, np.sum(bad.up * good.up, axis=-1)))
    worst = np.unravel_index(np.argmax(error), error.shape)
    message = f"up is not equivariant: differs by up to {math.degrees(error[worst]):.6g}°"
    with pytest.raises(AssertionError, match=re.escape(message)) as info:
        pft.assert_equivariant(broken, cam)
    assert f"at pixel ({worst[0]}, {worst[1]})" in str(info.value)
    assert "tolerance there 1e-09 rad" in str(info.value)
    # A uniform tolerance larger than the error lets it pass.
    pft.assert_equivariant(broken, cam, atol=float(error.max()) + 1e-9)


def test_assert_equivariant_checks_validity():
    class Invents(Resize):
        """Claims validity everywhere, also where the source left the image."""

        def _field(self, field):
            out = super()._field(field)
            up = np.where(out.valid[..., None], out.up, [0.0, -1.0])
            latitude = np.where(out.valid, out.latitude, 0.0)
            return pf.PerspectiveField(up, latitude)

    cam = pf.UnifiedSpherical.from_fov(16, 16, 4.0, xi=1.5)  # invalid outside a disc
    pft.assert_equivariant(Resize(16, 16), cam)
    with pytest.raises(AssertionError, match="valid after the transform but not for"):
        pft.assert_equivariant(Invents(16, 16), cam)


def test_strategy_arguments_are_checked():
    with pytest.raises(InvalidInputError, match="min_size"):
        pft.crops(4, 4, min_size=5)
    with pytest.raises(InvalidInputError, match="strength"):
        pft.homographies(4, 4, strength=0.3)
    with pytest.raises(InvalidInputError, match="kinds"):
        pft.transforms(kinds=("shear",))
    with pytest.raises(InvalidInputError, match="both width and height"):
        pft.transforms(width=4)
    with pytest.raises(TypeError, match="pfields transform"):
        pft.assert_equivariant("hflip", Pinhole.from_degrees(4, 4, vfov_deg=60))


# -- hypothesis stays optional ------------------------------------------------------------


def test_import_pfields_does_not_import_hypothesis():
    code = "import sys, pfields, pfields.transforms; print('hypothesis' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_testing_without_hypothesis_says_how_to_install_it():
    code = (
        "import sys; sys.modules['hypothesis'] = None\n"
        "try:\n    import pfields.testing\nexcept ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install pfields[testing]" in out.stdout
