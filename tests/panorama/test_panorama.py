"""Tests of panorama rendering, the synthetic panorama and the camera samplers.

Reference routes: (1) a panorama whose pixels hold their own world direction, rendered and
compared with ``Rᵀ camera.unproject`` of every view pixel (the exact answer); (2) the
labelled-axes panorama of py360convert (tests/data) for named sign tests; (3)
``py360convert.e2p`` for pinhole views; (4) ``perspective_field`` against image
structure: world verticals are meridians of the panorama, so a panorama that varies
only with longitude has its isophotes along the up vectors.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.cameras import camera_from_world
from pfields.conventions import pixel_centers
from pfields.errors import InvalidInputError, InvalidTypeError
from pfields.panorama import PRESETS, RenderMaps, View
from pfields.panorama.synthetic import _scene
from pfields.testing import cameras

DATA = Path(__file__).resolve().parents[1] / "data"
DEG = math.pi / 180

# -- helpers -----------------------------------------------------------------------------


def direction_panorama(height: int, dtype: type = np.float32) -> np.ndarray:
    """(H, 2H, 3) panorama whose pixel (i, j) holds the world unit direction of its centre."""
    width = 2 * height
    lon = (np.arange(width) + 0.5) * (2 * math.pi / width) - math.pi
    lat = math.pi / 2 - (np.arange(height) + 0.5) * (math.pi / height)
    lon_g, lat_g = np.meshgrid(lon, lat)
    c = np.cos(lat_g)
    return np.stack([c * np.sin(lon_g), -np.sin(lat_g), c * np.cos(lon_g)], -1).astype(dtype)


def expected_directions(camera: pf.Camera, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World direction of every view pixel centre (float64), and validity."""
    rays, valid = camera.unproject(pixel_centers(camera.width, camera.height))
    return rays @ camera_from_world(camera.roll, camera.pitch, yaw), valid


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1))


def warped(base: pf.Camera, seed: int) -> pf.Warped:
    """A Warped camera: the base seen through a mild random homography."""
    rng = np.random.default_rng(seed)
    w, h = base.width, base.height
    centre = np.array([[1, 0, -w / 2], [0, 1, -h / 2], [0, 0, 1.0]])
    a = np.eye(3) + np.diag([0.1, 0.1, 0.0]) * rng.uniform(-1, 1, 3)
    a[0, 1], a[1, 0] = rng.uniform(-0.1, 0.1, 2)
    a[2, :2] = rng.uniform(-0.3, 0.3, 2) / max(w, h)
    hom = np.linalg.inv(centre) @ a @ centre
    return pf.Warped(base, hom, w, h)


PANO_H = 64
PIXEL = math.pi / PANO_H  # angular pixel pitch of the 2:1 test panorama, radians
# Linear: OpenCV quantises sub-pixel positions to 1/32 px (≤ 1/64 px per axis, √2 for
# both), and interpolating unit vectors a pixel (δ = PIXEL) apart bends the chord by at
# most δ²/8 per axis (≤ δ²/4); float32 storage adds ~1e-7.
TOLERANCE = {
    "linear": math.sqrt(2) * PIXEL / 64 + PIXEL**2 / 4 + 1e-6,
    # Nearest: half a pixel per axis.
    "nearest": math.sqrt(2) * PIXEL / 2 + 1e-6,
    # Keys' cubic with a = −0.75 does not reproduce linear functions: up to ~0.05 px
    # per axis (measured 0.048 on a ramp), plus the quantisation and chord terms.
    "cubic": math.sqrt(2) * PIXEL * (0.06 + 1 / 64) + PIXEL**2 / 4 + 1e-6,
}
DIRECTIONS = direction_panorama(PANO_H)

# -- orientation: every view pixel sees its own ray --------------------------------------


@given(
    cam=cameras(min_size=2, max_size=24),
    yaw=st.floats(-2 * math.pi, 2 * math.pi),
    interpolation=st.sampled_from(["linear", "nearest", "cubic"]),
    warp=st.booleans(),
    seed=st.integers(0, 1000),
)
def test_view_pixels_see_their_rays_every_model(cam, yaw, interpolation, warp, seed):
    camera = warped(cam, seed) if warp else cam
    view = pf.render(DIRECTIONS, camera, yaw=yaw, interpolation=interpolation)
    expected, valid = expected_directions(camera, yaw)
    np.testing.assert_array_equal(view.valid, valid)
    if not valid.any():
        return
    error = angle_between(view.image[valid], expected[valid])
    assert error.max() <= TOLERANCE[interpolation], (error.max(), TOLERANCE[interpolation])
    assert np.isnan(view.image[~valid]).all()


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
@pytest.mark.parametrize("roll", [0.0, 0.7])
def test_views_through_the_poles_are_continuous(pitch, roll):
    # The zenith / nadir: samples above the first row come from the row reflected
    # across the pole, so the direction stays exact (a clamp would err by ≈ PIXEL/2).
    cam = pf.Pinhole.from_degrees(40, 30, vfov_deg=40, roll_deg=math.degrees(roll))
    cam = cam.replace(pitch=pitch)
    view = pf.render(DIRECTIONS, cam, yaw=0.3)
    expected, _ = expected_directions(cam, 0.3)
    assert angle_between(view.image, expected).max() <= TOLERANCE["linear"]


def test_many_samples_near_a_pole():
    # A coarse panorama (H = 8) seen straight up by a 120×100 view: most samples lie
    # within 1.5 rows of the zenith, more than one row of the pole-strip tables (4096).
    height = 8
    pixel = math.pi / height
    cam = pf.Pinhole.from_degrees(120, 100, vfov_deg=60, pitch_deg=90)
    maps = pf.render_maps(cam, (height, 2 * height), yaw=0.2)
    assert maps._polar_index.size > 4096
    view = maps.apply(direction_panorama(height, np.float64))
    expected, _ = expected_directions(cam, 0.2)
    # Interpolated unit vectors a coarse pixel apart: the chord term dominates.
    assert angle_between(view.image, expected).max() <= math.sqrt(2) * pixel / 64 + pixel**2 / 4


def test_longitude_wraps_across_the_seam():
    cam = pf.Pinhole.from_degrees(32, 16, vfov_deg=30)
    view = pf.render(DIRECTIONS, cam, yaw=math.pi)  # looking at the seam (−Z)
    expected, _ = expected_directions(cam, math.pi)
    assert angle_between(view.image, expected).max() <= TOLERANCE["linear"]


def test_pinhole_fast_path_matches_the_generic_path():
    # Pinhole maps use a separable formula; Warped(identity) goes through unproject.
    cam = pf.Pinhole(64, 48, 40.0, 45.0, 30.0, 26.0, roll=0.4, pitch=-0.3)
    fast = pf.render_maps(cam, (1024, 2048), yaw=1.1)
    generic = pf.render_maps(pf.Warped(cam, np.eye(3), 64, 48), (1024, 2048), yaw=1.1)
    dx = np.abs(fast.map_x.astype(np.float64) - generic.map_x)
    dx = np.minimum(dx, 2048 - dx)  # the same longitude on either side of the seam
    assert dx.max() < 1e-3
    assert np.abs(fast.map_y.astype(np.float64) - generic.map_y).max() < 1e-3


def test_maps_are_precise_against_float64():
    # map_x, map_y hold the float64 position rounded once to float32 (≤ 1.2e-4 px at 2048).
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=90, roll_deg=20, pitch_deg=35)
    maps = pf.render_maps(cam, (1024, 2048), yaw=-2.0)
    d, _ = expected_directions(cam, -2.0)
    lon = np.arctan2(d[..., 0], d[..., 2])
    lat = np.arcsin(np.clip(-d[..., 1], -1, 1))
    x, y = 1024 + lon * 2048 / (2 * math.pi), 512 - lat * 1024 / math.pi
    assert np.abs(maps.map_x - x).max() < 2.5e-4
    assert np.abs(maps.map_y - y).max() < 2.5e-4
    assert maps.map_x.dtype == np.float32


# -- laws: identity, yaw as a column shift, mirror symmetry ---------------------------------


def test_the_panorama_camera_sees_the_panorama_itself():
    pano = pf.synthetic_panorama(128, 64, seed=1)
    for interpolation in ("nearest", "linear", "cubic"):
        view = pf.render(pano, pf.Equirectangular.panorama(128, 64), interpolation=interpolation)
        assert view.valid.all()
        # Every map lands on a pixel centre (to ~1e-13 px): the identity.
        np.testing.assert_array_equal(view.image, pano)


@given(cam=cameras(min_size=4, max_size=24), k=st.integers(-300, 300), yaw=st.floats(-4, 4))
def test_yaw_is_a_shift_of_panorama_columns(cam, k, yaw):
    # Rolling the panorama right by k columns moves every longitude by k·2π/W, which a
    # camera compensates by turning right by the same angle.
    rng = np.random.default_rng(abs(k))
    pano = rng.random((32, 64, 2)).astype(np.float64)
    shifted = np.roll(pano, k, axis=1)
    a = pf.render(shifted, cam, yaw=yaw + k * 2 * math.pi / 64, interpolation="linear")
    b = pf.render(pano, cam, yaw=yaw, interpolation="linear")
    np.testing.assert_array_equal(a.valid, b.valid)
    # Identical but for the float32 rounding of the maps and 1/32 px quantisation: two
    # positions within 1/32 px of each other sample values in [0, 1) differing by < 1/16.
    assert np.nanmax(np.abs(a.image - b.image), initial=0.0) < 1 / 16


@given(
    cam=cameras(["pinhole", "unified"], min_size=4, max_size=24),
    yaw=st.floats(-math.pi, math.pi),
)
def test_a_mirrored_world_is_a_mirrored_view(cam, yaw):
    # Mirroring the world (x → −x) mirrors the panorama's columns, turns yaw into −yaw
    # and flips the camera horizontally (cx → W − cx, roll → −roll, DESIGN.md §4 HFlip).
    flipped = cam.replace(cx=cam.width - cam.cx, roll=-cam.roll)
    a = pf.render(DIRECTIONS, cam, yaw=yaw)
    b = pf.render(np.ascontiguousarray(DIRECTIONS[:, ::-1]), flipped, yaw=-yaw)
    np.testing.assert_array_equal(a.valid, b.valid[:, ::-1])
    # The mirrored panorama holds D(mirror(d)) at direction d: b sees a's values, mirrored.
    mirrored = b.image[:, ::-1]
    ok = a.valid
    assert angle_between(a.image[ok], mirrored[ok]).max(initial=0.0) <= 2 * TOLERANCE["linear"]


# -- named sign tests with the labelled-axes panorama --------------------------------------

FACES = {
    "+Z": (252, 1, 7),  # red, centre
    "+X": (113, 245, 22),  # green, right of centre
    "-X": (255, 255, 0),  # yellow, left of centre
    "-Z": (30, 45, 255),  # blue, at the seam
    "top": (220, 59, 254),  # magenta
    "bottom": (33, 255, 255),  # cyan
}


@pytest.fixture(scope="module")
def axes() -> np.ndarray:
    return pf.read_image(DATA / "labelled_axes_equirect.png")


def face_of(pixels: np.ndarray) -> str:
    """The face whose colour most pixels are nearest to (white letters ignored)."""
    names = [*FACES, "letters"]
    palette = np.array([*FACES.values(), (255, 255, 255)], dtype=np.float64)
    flat = pixels.reshape(-1, 3).astype(np.float64)
    nearest = np.argmin(((flat[:, None, :] - palette[None]) ** 2).sum(-1), axis=1)
    counts = np.bincount(nearest, minlength=len(names))[:-1]
    return names[int(np.argmax(counts))]


@pytest.mark.parametrize(
    ("yaw", "face"),
    [(0.0, "+Z"), (math.pi / 2, "+X"), (-math.pi / 2, "-X"), (math.pi, "-Z"), (-math.pi, "-Z")],
)
def test_yaw_turns_right_toward_plus_x(axes, yaw, face):
    cam = pf.Pinhole.from_degrees(48, 48, vfov_deg=40)
    assert face_of(pf.render(axes, cam, yaw=yaw).image) == face


def test_small_positive_yaw_brings_plus_x_in_from_the_right(axes):
    cam = pf.Pinhole.from_degrees(64, 32, vfov_deg=40)
    image = pf.render(axes, cam, yaw=math.pi / 4).image
    assert face_of(image[:, :20]) == "+Z"
    assert face_of(image[:, -20:]) == "+X"


@pytest.mark.parametrize(("pitch_deg", "face"), [(80, "top"), (-80, "bottom")])
def test_positive_pitch_looks_up(axes, pitch_deg, face):
    cam = pf.Pinhole.from_degrees(48, 48, vfov_deg=20, pitch_deg=pitch_deg)
    assert face_of(pf.render(axes, cam).image) == face


def test_positive_roll_puts_the_sky_on_the_image_left(axes):
    # roll > 0 tilts the up vectors to the image left: with roll = 90° the up vector
    # at the centre is (−1, 0), so the top face is on the left, the bottom on the right.
    cam = pf.Pinhole.from_degrees(64, 64, vfov_deg=100, roll_deg=90)
    image = pf.render(axes, cam).image
    assert face_of(image[:, :10]) == "top"
    assert face_of(image[:, -10:]) == "bottom"
    assert face_of(image[28:36, 28:36]) in ("+Z", "letters")
    up = pf.perspective_at(cam, [[32.0, 32.0]]).up[0]
    np.testing.assert_allclose(up, [-1.0, 0.0], atol=1e-12)


# -- agreement with py360convert.e2p -------------------------------------------------------


@pytest.mark.parametrize(
    ("hfov_deg", "vfov_deg", "yaw_deg", "pitch_deg", "roll_deg", "size"),
    [
        (80, 60, 30, 15, 20, (48, 64)),
        (60, 60, -120, -40, -35, (40, 40)),
        (100, 75, 179, 70, 5, (30, 50)),
        (50, 90, -90, -85, 60, (64, 36)),
    ],
)
def test_agrees_with_py360convert_e2p(hfov_deg, vfov_deg, yaw_deg, pitch_deg, roll_deg, size):
    py360convert = pytest.importorskip("py360convert")
    h, w = size
    # py360convert's conventions (read from its source, xyzpers / uv2coor): pixel j at
    # x = −tan(hfov/2) + j·2 tan(hfov/2)/(w − 1) with integer centres, i.e. a pfields
    # pinhole with fx = (w − 1) / (2 tan(hfov/2)), cx = w/2 (likewise y); u = yaw,
    # v = pitch, in_rot = roll, all in degrees and with pfields' signs.
    cam = pf.Pinhole(
        w,
        h,
        (w - 1) / (2 * math.tan(math.radians(hfov_deg) / 2)),
        (h - 1) / (2 * math.tan(math.radians(vfov_deg) / 2)),
        w / 2,
        h / 2,
        roll=math.radians(roll_deg),
        pitch=math.radians(pitch_deg),
    )
    pano = direction_panorama(128)
    theirs = py360convert.e2p(pano, (hfov_deg, vfov_deg), yaw_deg, pitch_deg, (h, w), roll_deg)
    ours = pf.render(pano, cam, yaw=math.radians(yaw_deg)).image
    # Both quantise positions to 1/32 px and interpolate linearly; e2p builds its
    # maps in float32 (~1e-4 px at this size): the directions agree to 1/32 px.
    pixel = math.pi / 128
    assert angle_between(ours, theirs).max() <= math.sqrt(2) * pixel / 32 + pixel**2 / 4


def test_agrees_with_py360convert_through_the_interop_module():
    # pfields.interop.py360convert (another branch) converts e2p's arguments; when both it
    # and py360convert are present, its camera renders e2p's view.
    py360convert = pytest.importorskip("py360convert")
    interop = pytest.importorskip("pfields.interop.py360convert")
    args = {"fov_deg": (80, 60), "u_deg": -150, "v_deg": 25, "out_hw": (48, 64), "in_rot_deg": -30}
    cam, yaw = interop.camera_from_e2p(**args)
    pano = direction_panorama(128)
    theirs = py360convert.e2p(
        pano, args["fov_deg"], args["u_deg"], args["v_deg"], args["out_hw"], args["in_rot_deg"]
    )
    ours = pf.render(pano, cam, yaw=yaw).image
    pixel = math.pi / 128
    assert angle_between(ours, theirs).max() <= math.sqrt(2) * pixel / 32 + pixel**2 / 4


def test_agrees_with_py360convert_on_a_real_image(axes):
    py360convert = pytest.importorskip("py360convert")
    h = w = 64
    f = (w - 1) / (2 * math.tan(math.radians(70) / 2))
    cam = pf.Pinhole(w, h, f, f, w / 2, h / 2, roll=0.3, pitch=0.2)
    theirs = py360convert.e2p(axes, 70, 40, math.degrees(0.2), (h, w), math.degrees(0.3))
    ours = pf.render(axes, cam, yaw=math.radians(40)).image
    diff = np.abs(ours.astype(int) - theirs.astype(int))
    # Same maps up to float32 rounding: identical but for rare rounding flips at edges.
    assert np.mean(diff) < 0.5
    assert np.mean(diff > 2) < 0.01


# -- the view agrees with its perspective field ----------------------------------------------


@given(
    cam=cameras(
        min_size=24, max_size=40, pitch=(-1.0, 1.0), roll=(-1.5, 1.5), vfov=(20 * DEG, 90 * DEG)
    ),
    yaw=st.floats(-math.pi, math.pi),
)
def test_world_verticals_run_along_the_up_vectors(cam, yaw):
    # A panorama that varies only with longitude: its isophotes are meridians, the
    # images of world-vertical lines, so the image gradient is ⊥ the up vector.
    width, height = 1024, 512
    lon = (np.arange(width) + 0.5) * (2 * math.pi / width) - math.pi
    pano = np.broadcast_to(np.sin(2 * lon), (height, width)).astype(np.float64).copy()
    view = pf.render(pano, cam, yaw=yaw)
    field = pf.perspective_field(cam)
    gy, gx = np.gradient(view.image)
    norm = np.hypot(gx, gy)
    ok = field.valid & np.isfinite(norm) & (np.abs(field.latitude) < 1.2)
    # Interior pixels whose 3×3 neighbourhood is valid (np.gradient is central there).
    inner = np.zeros_like(ok)
    inner[1:-1, 1:-1] = True
    ok &= inner & (norm > 0.3 * np.nanmax(np.where(ok, norm, np.nan), initial=0.0))
    if ok.sum() < 5:
        return
    cosine = (gx * field.up[..., 0] + gy * field.up[..., 1])[ok] / norm[ok]
    # Central differences of a smooth view: the gradient direction is off by O(h²) in
    # the angle a pixel spans (here ≤ 0.07 rad); over 600 random cameras of this
    # strategy the worst |cos| was 0.047 and the medians < 0.005. A field wrong by 10°
    # gives 0.17, random directions ~0.64.
    assert np.abs(cosine).max() < 0.08
    assert np.median(np.abs(cosine)) < 0.01


def test_synthetic_scene_edges_run_along_the_up_vectors():
    # A pillar of the scene, seen by a rolled and pitched camera: along its silhouette
    # the image changes across the up vector, not along it.
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    pillar = max(
        (s for s in _scene(0) if s.kind == "cylinder"),
        key=lambda s: s.top / math.hypot(s.x, s.z),
    )
    distance = math.hypot(pillar.x, pillar.z)
    bearing = math.atan2(pillar.x, pillar.z)
    half = math.asin(pillar.size[0] / distance)
    cam = pf.Pinhole.from_degrees(320, 320, vfov_deg=60, roll_deg=25, pitch_deg=15)
    view = pf.render(pano, cam, yaw=bearing).image.astype(np.float64)
    rotation = camera_from_world(cam.roll, cam.pitch, bearing)
    tangent = math.sqrt(distance**2 - pillar.size[0] ** 2)
    across, along = [], []
    for side in (-1, 1):
        lon = bearing + side * half
        for height in np.linspace(pf.panorama.EYE_HEIGHT + 0.3, pillar.top - 1.0, 40):
            world = np.array([math.sin(lon), -(height - pf.panorama.EYE_HEIGHT) / tangent, 0.0])
            world[2] = math.cos(lon)
            xy, ok = cam.project(rotation @ world)
            if not ok or not (8 <= xy[0] <= 312 and 8 <= xy[1] <= 312):
                continue
            up = pf.perspective_at(cam, xy[None]).up[0]
            normal = np.array([-up[1], up[0]])

            def sample(p):
                return view[int(p[1]), int(p[0])]

            across.append(np.abs(sample(xy + 3 * normal) - sample(xy - 3 * normal)).sum())
            along.append(np.abs(sample(xy + 3 * up) - sample(xy - 3 * up)).sum())
    assert len(across) > 40
    assert np.median(across) > 40  # a silhouette: pillar on one side, background on the other
    assert np.median(along) < 0.2 * np.median(across)


# -- dtypes, channels, fill, reuse ---------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
@pytest.mark.parametrize("channels", [None, 1, 3, 4, 5, 9])
def test_dtype_and_channels_are_kept(dtype, channels):
    rng = np.random.default_rng(0)
    shape = (32, 64) if channels is None else (32, 64, channels)
    top = 250 if dtype == np.uint8 else 60000
    pano = (rng.random(shape) * top).astype(dtype)
    cam = pf.Pinhole.from_degrees(12, 10, vfov_deg=60, roll_deg=5)
    view = pf.render(pano, cam, yaw=0.5)
    assert view.image.dtype == pano.dtype
    assert view.image.shape == (10, 12) + (() if channels is None else (channels,))
    if channels and channels > 1:
        # Channels are independent: each one rendered alone gives the same result.
        for k in range(channels):
            alone = pf.render(np.ascontiguousarray(pano[..., k]), cam, yaw=0.5).image
            np.testing.assert_array_equal(view.image[..., k], alone)


def test_unseen_pixels_are_filled_and_reported():
    # ξ = 1.5 > 1: the image is a disc; pixels outside it are invalid.
    cam = pf.UnifiedSpherical(40, 40, 10.0, 10.0, 20.0, 20.0, 1.5)
    _, valid = cam.unproject(pixel_centers(40, 40))
    assert 0 < valid.sum() < valid.size
    floats = pf.render(DIRECTIONS, cam)
    np.testing.assert_array_equal(floats.valid, valid)
    assert np.isnan(floats.image[~valid]).all()
    assert np.isfinite(floats.image[valid]).all()
    grey = (np.arange(64 * 128).reshape(64, 128) % 200 + 10).astype(np.uint8)
    ints = pf.render(grey, cam, fill=255)
    assert (ints.image[~valid] == 255).all()
    assert (ints.image[valid] < 255).all()
    assert (pf.render(grey, cam).image[~valid] == 0).all()
    for fill in (np.float32("nan"), float("nan"), -1.0):
        filled = pf.render(DIRECTIONS, cam, fill=fill).image[~valid]
        assert np.isnan(filled).all() if np.isnan(fill) else (filled == fill).all()
    with pytest.raises(InvalidInputError, match="fill"):
        pf.render(grey, cam, fill=float("nan"))


def test_maps_are_reusable_and_match_render():
    cam = pf.UnifiedSpherical.from_fov(30, 20, 2.0, xi=0.8, roll=0.2, pitch=0.4)
    maps = pf.render_maps(cam, DIRECTIONS.shape[:2], yaw=-1.0)
    assert isinstance(maps, RenderMaps)
    for interpolation in ("nearest", "linear", "cubic"):
        direct = pf.render(DIRECTIONS, cam, yaw=-1.0, interpolation=interpolation)
        reused = maps.apply(DIRECTIONS, interpolation=interpolation)
        assert isinstance(reused, View)
        np.testing.assert_array_equal(direct.image, reused.image)
        np.testing.assert_array_equal(direct.valid, reused.valid)
    other = (DIRECTIONS * 255 + 0.5).clip(0, 255).astype(np.uint8)
    assert maps.apply(other).image.dtype == np.uint8
    view = maps.apply(DIRECTIONS)  # a frozen dataclass
    assert view.image.shape == (20, 30, 3)
    assert view.valid.shape == (20, 30)
    assert set(view.as_dict()) == {"image", "valid"}
    assert not maps.map_x.flags.writeable
    with pytest.raises(InvalidInputError, match=r"shape \(64, 128\)"):
        maps.apply(np.zeros((32, 64, 3), np.float32))


@given(
    cam=cameras(min_size=2, max_size=24),
    yaw=st.floats(-2 * math.pi, 2 * math.pi),
    interpolation=st.sampled_from(["linear", "nearest", "cubic"]),
)
def test_fixed_point_maps_see_the_rays_within_the_same_tolerance(cam, yaw, interpolation):
    # Fixed-point tables round positions to 1/32 px: within the 1/64 px per axis that
    # TOLERANCE already allows (OpenCV 4 quantises float maps the same way).
    maps = pf.render_maps(cam, DIRECTIONS.shape[:2], yaw=yaw, fixed_point=True)
    assert maps.fixed_point
    view = maps.apply(DIRECTIONS, interpolation=interpolation)
    expected, valid = expected_directions(cam, yaw)
    np.testing.assert_array_equal(view.valid, valid)
    if valid.any():
        error = angle_between(view.image[valid], expected[valid])
        assert error.max() <= TOLERANCE[interpolation], (error.max(), TOLERANCE[interpolation])
    assert np.isnan(view.image[~valid]).all()


def test_fixed_point_maps_differ_from_float_maps_by_the_rounding_only():
    pano = pf.synthetic_panorama(512, 256, seed=1)
    cam = pf.Pinhole.from_degrees(96, 64, vfov_deg=70, roll_deg=12, pitch_deg=80)
    float_maps = pf.render_maps(cam, pano.shape[:2], yaw=0.8)
    fixed_maps = pf.render_maps(cam, pano.shape[:2], yaw=0.8, fixed_point=True)
    assert not float_maps.fixed_point
    assert fixed_maps._polar_index.size > 0  # the pole strips go through it too
    np.testing.assert_array_equal(fixed_maps.map_x, float_maps.map_x)
    # Nearest keeps the float tables: identical.
    np.testing.assert_array_equal(
        fixed_maps.apply(pano, interpolation="nearest").image,
        float_maps.apply(pano, interpolation="nearest").image,
    )
    # Linear: a 1/64 px shift moves a uint8 value by at most the local gradient / 64.
    a = float_maps.apply(pano).image.astype(int)
    b = fixed_maps.apply(pano).image.astype(int)
    gradient = max(np.abs(np.diff(pano.astype(int), axis=k)).max() for k in (0, 1))
    assert np.abs(a - b).max() <= math.ceil(2 * gradient / 64) + 1
    with pytest.raises(pf.InvalidTypeError, match="fixed_point"):
        pf.render_maps(cam, pano.shape[:2], fixed_point="yes")


def test_strided_panoramas_render_like_contiguous_ones():
    pano = pf.synthetic_panorama(128, 64, seed=2)
    cam = pf.Pinhole.from_degrees(16, 12, vfov_deg=60, pitch_deg=85, roll_deg=10)
    for strided in (pano[..., ::-1], pano[:, ::-1], np.asfortranarray(pano), pano[..., :2]):
        expected = pf.render(np.ascontiguousarray(strided), cam, yaw=0.3).image
        np.testing.assert_array_equal(pf.render(strided, cam, yaw=0.3).image, expected)


def test_render_does_not_write_into_the_panorama():
    pano = DIRECTIONS.copy()
    pf.render(pano, pf.Pinhole.from_degrees(8, 8, vfov_deg=170, pitch_deg=89), yaw=3.0)
    np.testing.assert_array_equal(pano, DIRECTIONS)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"panorama": [[1, 2]]}, InvalidTypeError, "numpy array"),
        ({"panorama": np.zeros((8, 16), np.int32)}, InvalidTypeError, "uint8, uint16"),
        ({"panorama": np.zeros((8, 16, 3, 1), np.uint8)}, InvalidInputError, r"\(H, W\)"),
        ({"panorama": np.zeros((8, 1), np.uint8)}, InvalidInputError, "width"),
        ({"panorama": np.zeros((3, 6), np.uint8)}, InvalidInputError, "height"),
        ({"camera": "pinhole"}, InvalidTypeError, "camera"),
        ({"yaw": float("nan")}, InvalidInputError, "yaw"),
        ({"interpolation": "bicubic"}, InvalidInputError, "interpolation"),
        ({"fill": 300}, InvalidInputError, "fill"),
    ],
)
def test_bad_input_is_named(kwargs, error, match):
    args = {
        "panorama": np.zeros((8, 16, 3), np.uint8),
        "camera": pf.Pinhole.from_degrees(4, 4, vfov_deg=60),
    }
    args.update(kwargs)
    panorama, camera = args.pop("panorama"), args.pop("camera")
    with pytest.raises(error, match=match):
        pf.render(panorama, camera, **args)


def test_render_maps_bad_shape():
    cam = pf.Pinhole.from_degrees(4, 4, vfov_deg=60)
    with pytest.raises(InvalidInputError, match=r"pano\.shape"):
        pf.render_maps(cam, (8, 16, 3))
    with pytest.raises(InvalidInputError, match="height"):
        pf.render_maps(cam, (0, 16))


# -- the synthetic panorama ------------------------------------------------------------------


def test_synthetic_panorama_is_deterministic():
    a = pf.synthetic_panorama(256, 128, seed=4)
    b = pf.synthetic_panorama(256, 128, seed=4)
    c = pf.synthetic_panorama(256, 128, seed=5)
    assert a.shape == (128, 256, 3)
    assert a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert np.mean(a != c) > 0.05


def test_synthetic_panorama_has_sky_ground_and_structures():
    pano = pf.synthetic_panorama(512, 256, seed=0).astype(int)
    top, bottom = pano[:10], pano[-10:]
    assert (top[..., 2] > top[..., 0]).all()  # blue sky at the zenith
    assert (bottom[..., 0] >= bottom[..., 2]).mean() > 0.9  # warm ground at the nadir
    # Vertical structures: columns with long constant runs above the horizon that are
    # not sky-coloured; the horizon row separates sky (above) and ground (below).
    above = pano[64:127]
    not_sky = above[..., 2] <= above[..., 0] + 20
    assert not_sky.any(axis=0).mean() > 0.2
    # Vertical edges: big horizontal steps that persist over many rows.
    step = np.abs(np.diff(above, axis=1)).sum(-1) > 60
    assert (step.sum(axis=0) > 20).sum() > 20


def test_synthetic_panorama_layout_is_resolution_independent():
    small = pf.synthetic_panorama(256, 128, seed=2).astype(float)
    large = pf.synthetic_panorama(1024, 512, seed=2).astype(float)
    down = large.reshape(128, 4, 256, 4, 3).mean(axis=(1, 3))
    assert np.median(np.abs(small - down)) < 8


@pytest.mark.parametrize(
    ("kwargs", "match"), [({"width": 0}, "width"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed")]
)
def test_synthetic_panorama_bad_input(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        pf.synthetic_panorama(**{"width": 16, "height": 8, **kwargs})


# -- camera samplers ---------------------------------------------------------------------------


def _angles(cams):
    return (
        np.array([c.roll for c in cams]),
        np.array([c.pitch for c in cams]),
        np.array([c.vfov for c in cams]),
    )


def test_default_distribution_is_the_papers_training_set():
    cams = pf.sample_cameras(3000, np.random.default_rng(1))
    roll, pitch, vfov = _angles(cams)
    for values, (low, high) in [(roll, (-45, 45)), (pitch, (-90, 90)), (vfov, (30, 120))]:
        deg = np.degrees(values)
        assert deg.min() >= low - 1e-9
        assert deg.max() <= high + 1e-9
        # Uniform: the extremes are reached and the mean sits in the middle.
        assert deg.min() < low + 0.05 * (high - low)
        assert deg.max() > high - 0.05 * (high - low)
        assert abs(deg.mean() - (low + high) / 2) < 0.03 * (high - low)
    assert all(isinstance(c, pf.Pinhole) and (c.width, c.height) == (320, 320) for c in cams)
    assert all(c.cx == 160 and c.cy == 160 for c in cams)


@pytest.mark.parametrize("preset", ["stanford2d3d", "tartanair", "training"])
def test_presets(preset):
    cams = pf.sample_cameras(500, np.random.default_rng(2), preset=preset)
    for values, key in zip(_angles(cams), ("roll_range", "pitch_range", "vfov_range"), strict=True):
        low, high = PRESETS[preset][key]
        assert values.min() >= low - 1e-12
        assert values.max() <= high + 1e-12
    if preset == "tartanair":
        np.testing.assert_allclose(_angles(cams)[2], 74 * DEG, atol=1e-12)
    if preset == "stanford2d3d":
        assert np.degrees(_angles(cams)[1]).max() > 45


def test_sampling_is_deterministic_and_ranges_override():
    a = pf.sample_cameras(5, 7, roll_range=(0.1, 0.1), principal_point_range=(-0.1, 0.1))
    b = pf.sample_cameras(5, np.random.default_rng(7), roll_range=(0.1, 0.1),
                          principal_point_range=(-0.1, 0.1))  # fmt: skip
    assert a == b
    assert all(c.roll == 0.1 for c in a)
    assert all(abs(c.cx - 160) <= 32 and abs(c.cy - 160) <= 32 for c in a)
    assert len({c.cx for c in a}) == 5


@given(
    roll=st.tuples(st.floats(-3, 3), st.floats(-3, 3)).map(sorted),
    pitch=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)).map(sorted),
    vfov=st.tuples(st.floats(0.1, 3.0), st.floats(0.1, 3.0)).map(sorted),
    seed=st.integers(0, 2**32 - 1),
)
def test_samples_lie_in_their_ranges(roll, pitch, vfov, seed):
    cams = pf.sample_cameras(
        20, seed, width=16, height=12, roll_range=roll, pitch_range=pitch, vfov_range=vfov
    )
    r, p, v = _angles(cams)
    assert ((r >= roll[0]) & (r <= roll[1])).all()
    assert ((p >= pitch[0]) & (p <= pitch[1])).all()
    # vfov goes through fy = H / (2 tan(v/2)) and back: equal to rounding.
    assert ((v >= vfov[0] - 1e-12) & (v <= vfov[1] + 1e-12)).all()


@pytest.mark.parametrize("model", ["unified", "equirectangular"])
def test_other_models(model):
    ranges = {"xi": (0.5, 1.5)} if model == "unified" else None
    cams = pf.sample_cameras(50, 0, model=model, width=64, height=48, parameter_ranges=ranges)
    assert all(c.model == model for c in cams)
    assert all((c.width, c.height) == (64, 48) for c in cams)
    if model == "unified":
        xi = np.array([c.xi for c in cams])
        assert xi.min() >= 0.5
        assert xi.max() <= 1.5
    for cam in cams[:3]:  # each renders
        assert pf.render(DIRECTIONS, cam).image.shape == (48, 64, 3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": -1}, "n must"),
        ({"model": "fisheye"}, "model"),
        ({"preset": "nyu"}, "preset"),
        ({"pitch_range": (-2.0, 0.0)}, "pitch_range"),
        ({"vfov_range": (0.0, 1.0)}, "vfov_range"),
        ({"vfov_range": (1.0, math.pi)}, "vfov_range"),
        ({"roll_range": (0.5, 0.1)}, "roll_range"),
        ({"roll_range": (0.5,)}, "roll_range"),
    ],
)
def test_sampler_bad_input(kwargs, match):
    args = {"n": 3, "rng": 0, **kwargs}
    with pytest.raises(InvalidInputError, match=match):
        pf.sample_cameras(args.pop("n"), args.pop("rng"), **args)


def test_sampler_bad_rng():
    with pytest.raises(InvalidTypeError, match="rng"):
        pf.sample_cameras(3, "seed")
