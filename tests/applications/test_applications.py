import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import pfields as pf
from pfields.testing import cameras

PINHOLES = cameras(["pinhole"], min_size=8, max_size=64, roll=(-1.2, 1.2))


def exact_latitude(cam, xy):
    return pf.perspective_at(cam, np.asarray(xy, dtype=np.float64)).latitude


def corner_latitudes(cam):
    w, h = cam.width, cam.height
    return exact_latitude(cam, [[0, 0], [w, 0], [0, h], [w, h]])


# -- horizon_line -----------------------------------------------------------------------


@given(PINHOLES)
def test_pinhole_horizon_is_the_zero_latitude_line_clipped_to_the_image(cam):
    seg = pf.horizon_line(cam)
    assert seg.ndim == 3
    assert seg.shape[1:] == (2, 2)
    corners = corner_latitudes(cam)
    # The horizon crosses the image rectangle exactly when its corners are on both sides.
    crosses = corners.min() < -1e-9 and corners.max() > 1e-9
    if not crosses:
        assume(corners.min() > 1e-9 or corners.max() < -1e-9)  # skip touching cases
        assert seg.shape[0] == 0
        return
    assert seg.shape[0] == 1
    (a, b) = seg[0]
    t = np.linspace(0, 1, 11)[:, None]
    points = a + t * (b - a)
    # Closed form check: latitude 0 along the whole segment (float64: 1e-9 rad).
    assert np.abs(exact_latitude(cam, points)).max() < 1e-9
    # Both ends are on the image border.
    for x, y in (a, b):
        on_x = min(abs(x), abs(x - cam.width)) < 1e-9
        on_y = min(abs(y), abs(y - cam.height)) < 1e-9
        assert on_x or on_y
        assert -1e-9 <= x <= cam.width + 1e-9
        assert -1e-9 <= y <= cam.height + 1e-9


def test_pinhole_horizon_examples():
    level = pf.Pinhole.from_degrees(640, 480, vfov_deg=60)
    assert np.allclose(pf.horizon_line(level), [[[0, 240], [640, 240]]], atol=1e-12)
    up = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, pitch_deg=89.999)
    assert pf.horizon_line(up).shape == (0, 2, 2)
    straight_up = pf.Pinhole.from_fov(64, 48, 1.0, pitch=math.pi / 2)
    assert pf.horizon_line(straight_up).shape == (0, 2, 2)
    # Pitch 10°: horizon below the centre by fy·tan(10°) (closed form).
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, pitch_deg=10)
    y = 240 + cam.fy * math.tan(math.radians(10))
    assert np.allclose(pf.horizon_line(cam), [[[0, y], [640, y]]], atol=1e-9)


@given(cameras(["unified", "equirectangular"], min_size=6, max_size=40))
def test_horizon_of_other_models_has_latitude_zero(cam):
    seg = pf.horizon_line(cam, step=2.0)
    assert seg.shape[1:] == (2, 2)
    if seg.shape[0] == 0:
        return
    points = seg.reshape(-1, 2)
    lat = exact_latitude(cam, points)
    # Every contour point is refined onto the horizon by the root finder.
    assert np.all(np.isfinite(lat))
    assert np.abs(lat).max() < 1e-9


def test_horizon_of_a_warped_pinhole_is_a_straight_line():
    # A homography maps the pinhole's horizon line to a line: the traced contour's points
    # (each refined onto the horizon) must be collinear.
    base = pf.Pinhole.from_degrees(80, 60, vfov_deg=70, roll_deg=12, pitch_deg=-8)
    hom = np.array([[1.0, 0.08, 2.0], [0.03, 0.92, 4.0], [4e-4, 2e-4, 1.0]])
    cam = pf.Warped(base, hom, 80, 60)
    seg = pf.horizon_line(cam)
    assert seg.shape[0] > 20
    p = seg.reshape(-1, 2)
    assert np.abs(exact_latitude(cam, p)).max() < 1e-9
    centred = p - p.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    assert singular[1] / singular[0] < 1e-9
    # And it is the image of the base camera's exact line under the homography.
    ends = pf.horizon_line(base)[0]
    mapped = np.c_[ends, np.ones(2)] @ hom.T
    mapped = mapped[:, :2] / mapped[:, 2:]
    d = mapped[1] - mapped[0]
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    assert np.abs((p - mapped[0]) @ normal).max() < 1e-7


def test_fisheye_horizon_agrees_with_the_field_contour():
    cam = pf.UnifiedSpherical(160, 120, fx=70, fy=70, cx=80, cy=60, xi=0.9, roll=0.2, pitch=0.3)
    exact = pf.horizon_line(cam)
    from_field = pf.horizon_from_field(pf.perspective_field(cam))
    assert exact.shape[0] > 20
    assert from_field.shape[0] > 20
    # Each field-contour point lies within 0.05 px of the exact polyline's vertices'
    # chords; the chords of a 1-px grid are within ~1e-3 px of the curve.
    a, b = exact[:, 0], exact[:, 1]
    p = from_field.reshape(-1, 2)
    d = b - a
    t = np.clip(np.einsum("kij,ij->ki", p[:, None] - a[None], d) / (d * d).sum(-1), 0, 1)
    closest = a[None] + t[..., None] * d[None]
    distance = np.linalg.norm(p[:, None] - closest, axis=-1).min(axis=1)
    assert distance.max() < 0.05


@given(PINHOLES)
def test_horizon_from_a_pinhole_field_lies_on_the_exact_line(cam):
    seg = pf.horizon_from_field(pf.perspective_field(cam))
    if seg.shape[0] == 0:
        return
    ax, ay, az = cam.up_direction
    line = np.array([ax / cam.fx, ay / cam.fy, az - cam.cx * ax / cam.fx - cam.cy * ay / cam.fy])
    line /= np.hypot(line[0], line[1])
    p = seg.reshape(-1, 2)
    distance = np.abs(p @ line[:2] + line[2])
    # Linear interpolation of φ along a 1-px edge: sin φ = (q·a)/|q| with q·a linear,
    # so the root moves by at most h²/4 · |∂ log|q| / ∂x| ≤ 1/(4 min(fx, fy)) px.
    assert distance.max() <= 1 / (4 * min(cam.fx, cam.fy)) + 1e-9


def test_horizon_bad_input():
    with pytest.raises(pf.InvalidTypeError, match="camera"):
        pf.horizon_line("cam")
    cam = pf.UnifiedSpherical(16, 12, fx=10, fy=10, cx=8, cy=6, xi=0.5)
    with pytest.raises(pf.InvalidInputError, match="step"):
        pf.horizon_line(cam, step=0)
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        pf.horizon_from_field(np.zeros((3, 3)))


# -- vertical vanishing point -------------------------------------------------------------


def closed_form_vp(cam):
    ax, ay, az = cam.up_direction
    return np.array([cam.fx * ax + cam.cx * az, cam.fy * ay + cam.cy * az, az])


@given(PINHOLES, st.sampled_from([np.float64, np.float32]))
def test_vanishing_point_is_K_a_over_az(cam, dtype):
    field = pf.perspective_field(cam, dtype=dtype)
    assume(field.valid.sum() >= 2)
    vp = pf.vertical_vanishing_point(field)
    expected = closed_form_vp(cam)
    expected /= np.linalg.norm(expected)
    # Homogeneous comparison (up to sign), exact in float64, float32 up vectors: ~1e-6.
    tol = 1e-9 if dtype is np.float64 else 2e-5
    cross = np.cross(vp.homogeneous, expected)
    scale = max(cam.width, cam.height)
    # Pixel-coordinate homogeneous vectors mix units; compare after scaling x, y by 1/size.
    s = np.array([1 / scale, 1 / scale, 1.0])
    h1, h2 = vp.homogeneous * s, expected * s
    h1, h2 = h1 / np.linalg.norm(h1), h2 / np.linalg.norm(h2)
    assert np.linalg.norm(np.cross(h1, h2)) < tol, (vp, expected, cross)
    if abs(math.sin(cam.pitch)) > 0.05 and dtype is np.float64:
        assert vp.point is not None
        true = expected[:2] / expected[2]
        assert np.allclose(vp.point, true, rtol=1e-9, atol=1e-9 * scale)
        assert vp.residual < 1e-9 * scale
        assert vp.count == int(field.valid.sum())


def test_vanishing_point_examples():
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, roll_deg=10, pitch_deg=20)
    vp = pf.vertical_vanishing_point(pf.perspective_field(cam))
    ax, ay, az = cam.up_direction
    assert np.allclose(vp.point, [cam.fx * ax / az + cam.cx, cam.fy * ay / az + cam.cy])
    # Looking down: the nadir-side vanishing point is below the image (y > H).
    down = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=-30)
    assert pf.vertical_vanishing_point(pf.perspective_field(down)).point[1] > 48


@pytest.mark.parametrize("roll_deg", [0.0, 25.0, -70.0])
def test_vanishing_point_at_infinity_for_level_cameras(roll_deg):
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=roll_deg)
    vp = pf.vertical_vanishing_point(pf.perspective_field(cam))
    assert vp.point is None
    r = math.radians(roll_deg)
    direction = np.array([-math.sin(r), -math.cos(r)])
    assert abs(vp.homogeneous[2]) < 1e-12
    h = vp.homogeneous
    assert abs(h[0] * direction[1] - h[1] * direction[0]) < 1e-12
    assert vp.residual < 1e-12


def test_vanishing_point_mask_noise_and_degenerate_cases():
    cam = pf.Pinhole.from_degrees(96, 64, vfov_deg=70, roll_deg=-5, pitch_deg=35)
    field = pf.perspective_field(cam)
    mask = np.zeros(field.shape, bool)
    mask[40:, :30] = True
    vp = pf.vertical_vanishing_point(field, mask=mask)
    assert vp.count == mask.sum()
    true = closed_form_vp(cam)
    assert np.allclose(vp.point, true[:2] / true[2], rtol=1e-9)
    # With 1° of noise the point moves, but the residual reports it.
    rng = np.random.default_rng(0)
    angle = rng.normal(0, math.radians(1), field.shape)
    c, s = np.cos(angle), np.sin(angle)
    ux, uy = field.up[..., 0], field.up[..., 1]
    noisy = pf.PerspectiveField(np.stack([c * ux - s * uy, s * ux + c * uy], -1), field.latitude)
    rough = pf.vertical_vanishing_point(noisy)
    assert rough.residual > 0.1
    assert np.linalg.norm(rough.point - true[:2] / true[2]) < 0.1 * np.linalg.norm(
        true[:2] / true[2]
    )
    empty = pf.vertical_vanishing_point(field, mask=np.zeros(field.shape, bool))
    assert empty.point is None
    assert empty.count == 0
    assert math.isnan(empty.residual)
    with pytest.raises(pf.InvalidInputError, match="mask must have shape"):
        pf.vertical_vanishing_point(field, mask=np.ones((3, 3), bool))
    with pytest.raises(pf.InvalidTypeError, match="bool"):
        pf.vertical_vanishing_point(field, mask=np.ones(field.shape))


# -- retrieval ------------------------------------------------------------------------------


def test_retrieval_ranks_the_true_sprite_first_with_its_rotation():
    # Background: 120×90 pinhole; the box is centred on the principal point so that an
    # in-plane rotation about the box centre only changes the roll.
    bg_cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=70, roll_deg=8, pitch_deg=25)
    box = (40, 25, 40, 40)
    box_cam = pf.Pinhole(
        40, 40, bg_cam.fx, bg_cam.fy, 20.0, 20.0, roll=bg_cam.roll, pitch=bg_cam.pitch
    )

    def sprite(cam, size=20):
        s = size / 40
        return pf.perspective_field(
            pf.Pinhole(
                size,
                size,
                cam.fx * s,
                cam.fy * s,
                cam.cx * s,
                cam.cy * s,
                roll=cam.roll,
                pitch=cam.pitch,
            )
        )

    turned = box_cam.replace(roll=box_cam.roll - math.radians(15))
    sprites = [
        sprite(box_cam.replace(pitch=-0.4)),
        sprite(box_cam.replace(roll=0.5)),
        sprite(turned),  # the true camera, turned by −15°
        sprite(box_cam.replace(fx=20.0, fy=20.0)),
        sprite(box_cam.replace(pitch=1.0)),
    ]
    bg = pf.perspective_field(bg_cam)
    ranking = pf.rank_by_apfd(bg, box, sprites, rotations_deg=range(-30, 31, 5))
    assert ranking.indices[0] == 2
    assert ranking.rotations_deg[0] == 15.0
    # Bilinear resampling of a smooth field: a few hundredths of a degree.
    assert ranking.apfd[0] < math.radians(0.1)
    assert ranking.apfd[1] > 10 * ranking.apfd[0]
    assert ranking.table.shape == (5, 13)
    assert np.all(np.diff(ranking.apfd) >= 0)
    assert sorted(ranking.indices.tolist()) == list(range(5))
    # Without rotations the true sprite is penalised by its 15° of roll.
    fixed = pf.rank_by_apfd(bg, box, sprites, rotations_deg=[0.0])
    assert fixed.apfd[fixed.indices.tolist().index(2)] > math.radians(3)


@pytest.mark.parametrize("turn_deg", [-25.0, 10.0])
def test_retrieval_off_centre_box_turns_the_principal_point(turn_deg):
    # A box away from the principal point: turning the sprite about the box centre by θ
    # adds θ to the roll and turns the principal point about the centre (fx = fy). Build
    # the sprite as the box camera turned by −θ; the best rotation must be +θ.
    bg_cam = pf.Pinhole.from_degrees(160, 120, vfov_deg=75, roll_deg=-6, pitch_deg=18)
    x0, y0, w, h = 10, 60, 48, 48
    crop = bg_cam.replace(width=w, height=h, cx=bg_cam.cx - x0, cy=bg_cam.cy - y0)
    size, t = 32, math.radians(-turn_deg)
    s = size / w
    c, si = math.cos(t), math.sin(t)
    px, py = crop.cx * s - size / 2, crop.cy * s - size / 2
    turned = pf.Pinhole(
        size,
        size,
        crop.fx * s,
        crop.fy * s,
        size / 2 + c * px + si * py,
        size / 2 - si * px + c * py,
        roll=crop.roll + t,
        pitch=crop.pitch,
    )
    decoy = turned.replace(roll=turned.roll + math.radians(12))
    fields = [pf.perspective_field(decoy), pf.perspective_field(turned)]
    ranking = pf.rank_by_apfd(
        pf.perspective_field(bg_cam),
        (x0, y0, w, h),
        fields,
        rotations_deg=np.arange(-30.0, 31.0, 5.0),
    )
    assert ranking.indices.tolist() == [1, 0]
    assert ranking.rotations_deg[0] == turn_deg
    assert ranking.apfd[0] < math.radians(0.1)


def test_retrieval_exact_when_no_resampling_is_needed():
    cam = pf.Pinhole.from_degrees(50, 40, vfov_deg=60, roll_deg=-20, pitch_deg=-10)
    field = pf.perspective_field(cam)
    crop = pf.perspective_field(cam.replace(width=20, height=16, cx=cam.cx - 10, cy=cam.cy - 12))
    ranking = pf.rank_by_apfd(field, (10, 12, 20, 16), [crop], rotations_deg=[0.0])
    # resample_field interpolates on float32 channels: exact up to their rounding (~1e-7 rad)
    assert ranking.apfd[0] < 1e-7


def test_retrieval_bad_input():
    field = pf.perspective_field(pf.Pinhole.from_degrees(20, 10, vfov_deg=60))
    with pytest.raises(pf.InvalidInputError, match="box"):
        pf.rank_by_apfd(field, (15, 0, 10, 5), [field])
    with pytest.raises(pf.InvalidInputError, match="box"):
        pf.rank_by_apfd(field, (0, 0, 1.5, 5), [field])
    with pytest.raises(pf.InvalidInputError, match="sprite_fields"):
        pf.rank_by_apfd(field, (0, 0, 5, 5), [])
    with pytest.raises(pf.InvalidTypeError, match=r"sprite_fields\[1\]"):
        pf.rank_by_apfd(field, (0, 0, 5, 5), [field, "x"])
    with pytest.raises(pf.InvalidInputError, match="up_weight"):
        pf.rank_by_apfd(field, (0, 0, 5, 5), [field], up_weight=2)


# -- sliding window -------------------------------------------------------------------------


def coordinate_image(h, w):
    img = np.empty((h, w, 2), np.float64)
    img[..., 0] = np.arange(w)
    img[..., 1] = np.arange(h)[:, None]
    return img


def exact_predictor(field):
    """A predictor that reads the crop's offset from the coordinate image (no cheating:
    it returns the true field of exactly the crop it is given)."""

    def predict(crop):
        x0, y0 = (int(v) for v in crop[0, 0])
        h, w = crop.shape[:2]
        return field[y0 : y0 + h, x0 : x0 + w]

    return predict


@pytest.mark.parametrize(
    "cam",
    [
        pf.Pinhole.from_degrees(45, 30, vfov_deg=70, roll_deg=12, pitch_deg=-20),
        pf.UnifiedSpherical(45, 30, fx=9, fy=9, cx=22, cy=15, xi=1.3, roll=0.3, pitch=0.5),
        pf.Equirectangular.panorama(36, 18),
    ],
    ids=["pinhole", "fisheye", "panorama"],
)
@pytest.mark.parametrize(
    ("grid", "window"), [((12, 18), (0.5, 0.5)), ((3, 2), (0.5, 0.5)), ((1, 1), (1.0, 1.0))]
)
def test_sliding_window_reproduces_the_field_with_an_exact_predictor(cam, grid, window):
    field = pf.perspective_field(cam)
    image = coordinate_image(cam.height, cam.width)
    out = pf.sliding_window(exact_predictor(field), image, grid, window)
    assert out.shape == field.shape
    assert np.array_equal(out.valid, field.valid)
    v = field.valid
    assert np.abs(out.latitude[v] - field.latitude[v]).max() < 1e-12
    assert np.abs(out.up[v] - field.up[v]).max() < 1e-12


@given(
    cameras(min_size=4, max_size=32),
    st.integers(1, 6),
    st.integers(1, 6),
    st.floats(0.3, 1.0),
    st.floats(0.3, 1.0),
)
def test_sliding_window_exact_predictor_property(cam, rows, cols, fh, fw):
    field = pf.perspective_field(cam)
    image = coordinate_image(cam.height, cam.width)
    out = pf.sliding_window(exact_predictor(field), image, (rows, cols), (fh, fw))
    # Where windows cover the pixel the field is reproduced; elsewhere it is invalid.
    covered = np.zeros(field.shape, bool)
    wh, ww = math.ceil(fh * cam.height - 1e-9), math.ceil(fw * cam.width - 1e-9)
    for y0 in np.round(np.linspace(0, cam.height - wh, rows)).astype(int):
        for x0 in np.round(np.linspace(0, cam.width - ww, cols)).astype(int):
            covered[y0 : y0 + wh, x0 : x0 + ww] = True
    expected = field.valid & covered
    assert np.array_equal(out.valid, expected)
    assert np.abs(out.latitude[expected] - field.latitude[expected]).max(initial=0) < 1e-12
    assert np.abs(out.up[expected] - field.up[expected]).max(initial=0) < 1e-12


def test_sliding_window_means_and_renormalises():
    # A predictor returning up = (1, 0) in odd windows and (0, -1) in even ones.
    h, w = 10, 10
    calls = []

    def predict(crop):
        k = len(calls)
        calls.append(crop.shape)
        up = np.zeros((*crop.shape[:2], 2))
        up[..., 0 if k % 2 else 1] = 1.0 if k % 2 else -1.0
        return pf.PerspectiveField(up, np.full(crop.shape[:2], 0.1 * (k % 2)))

    out = pf.sliding_window(predict, np.zeros((h, w)), grid=(1, 2), window=(1.0, 1.0))
    assert calls == [(10, 10), (10, 10)]
    assert np.allclose(out.up, np.array([1, -1]) / math.sqrt(2))
    assert np.allclose(out.latitude, 0.05)
    assert out.dtype == np.float64


def test_sliding_window_keeps_float32_and_checks_predictions():
    cam = pf.Pinhole.from_degrees(20, 16, vfov_deg=60, pitch_deg=5)
    field = pf.perspective_field(cam, dtype=np.float32)
    out = pf.sliding_window(exact_predictor(field), coordinate_image(16, 20), grid=(2, 2))
    assert out.dtype == np.float32
    with pytest.raises(pf.InvalidInputError, match="must match the crop"):
        pf.sliding_window(lambda crop: field, coordinate_image(16, 20), grid=(2, 2))
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        pf.sliding_window(lambda crop: crop, coordinate_image(16, 20), grid=(2, 2))
    with pytest.raises(pf.InvalidInputError, match="window"):
        pf.sliding_window(exact_predictor(field), coordinate_image(16, 20), window=(0, 0.5))
    with pytest.raises(pf.InvalidInputError, match="grid"):
        pf.sliding_window(exact_predictor(field), coordinate_image(16, 20), grid=(0, 2))
    calls = []
    with pytest.raises(pf.InvalidInputError, match=r"MAX_WINDOWS = 65536.*32766 × 32766"):
        pf.sliding_window(calls.append, coordinate_image(16, 20), grid=(32766, 32766))
    with pytest.raises(pf.InvalidInputError, match=r"257 × 256 = 65792"):
        pf.sliding_window(calls.append, coordinate_image(16, 20), grid=(257, 256))
    assert not calls  # refused before the first window
    # One half-size window leaves the rest uncovered: invalid there.
    partial = pf.sliding_window(
        exact_predictor(field), coordinate_image(16, 20), grid=(1, 1), window=(0.5, 0.5)
    )
    assert partial.valid[:8, :10].all()
    assert not partial.valid[8:].any()
    assert not partial.valid[:, 10:].any()
    with pytest.raises(pf.InvalidTypeError, match="callable"):
        pf.sliding_window(None, coordinate_image(16, 20))


# -- object cutout --------------------------------------------------------------------------


def test_object_cutout_crops_with_margin_and_removes_background():
    cam = pf.Pinhole.from_degrees(100, 80, vfov_deg=60, pitch_deg=10)
    field = pf.perspective_field(cam)
    image = np.random.default_rng(1).integers(1, 256, (80, 100, 3), dtype=np.uint8)
    before = image.copy()
    mask = np.zeros((80, 100), bool)
    mask[30:50, 40:60] = True
    cut = pf.object_cutout(
        image,
        field,
        (40, 30, 20, 20),
        mask=mask,
        rng=np.random.default_rng(0),
        background_probability=1.0,
    )
    assert cut.box == (36, 26, 28, 28)
    assert cut.image.shape == (28, 28, 3)
    assert cut.field.shape == (28, 28)
    assert np.array_equal(cut.field.latitude, field.latitude[26:54, 36:64])
    assert cut.background_removed
    inside = mask[26:54, 36:64]
    assert np.array_equal(cut.image[inside], image[26:54, 36:64][inside])
    assert (cut.image[~inside] == 0).all()
    assert np.array_equal(image, before)
    # Margin clipped at the border; probability 0 keeps the background.
    edge = pf.object_cutout(image, field, (0, 0, 50, 10), mask=mask, background_probability=0.0)
    assert edge.box == (0, 0, 60, 12)
    assert not edge.background_removed
    assert np.array_equal(edge.image, image[:12, :60])


def test_object_cutout_background_probability():
    field = pf.perspective_field(pf.Pinhole.from_degrees(12, 10, vfov_deg=60))
    image = np.ones((10, 12), np.uint8)
    mask = np.zeros((10, 12), bool)
    rng = np.random.default_rng(7)
    n = 2000
    removed = sum(
        pf.object_cutout(image, field, (2, 2, 4, 4), mask=mask, rng=rng).background_removed
        for _ in range(n)
    )
    # Binomial(2000, 0.7): standard deviation 0.0102; allow 4 of them.
    assert abs(removed / n - 0.7) < 0.041
    # Without a mask the background is never removed.
    assert not pf.object_cutout(image, field, (2, 2, 4, 4), rng=rng).background_removed


def test_object_cutout_bad_input():
    field = pf.perspective_field(pf.Pinhole.from_degrees(12, 10, vfov_deg=60))
    image = np.zeros((10, 12))
    with pytest.raises(pf.InvalidInputError, match="matching the field"):
        pf.object_cutout(np.zeros((5, 5)), field, (0, 0, 2, 2))
    with pytest.raises(pf.InvalidInputError, match="box"):
        pf.object_cutout(image, field, (0, 0, 0, 2))
    with pytest.raises(pf.InvalidInputError, match="margin"):
        pf.object_cutout(image, field, (0, 0, 2, 2), margin=-1)
    with pytest.raises(pf.InvalidInputError, match="background_probability"):
        pf.object_cutout(image, field, (0, 0, 2, 2), background_probability=1.5)
    with pytest.raises(pf.InvalidTypeError, match="rng"):
        pf.object_cutout(image, field, (0, 0, 2, 2), rng="3")
    with pytest.raises(pf.InvalidInputError, match="mask"):
        pf.object_cutout(image, field, (0, 0, 2, 2), mask=np.zeros((3, 3), bool))
