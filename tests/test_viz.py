import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields import viz
from pfields._contours import candidate_cells, contour_segments


def pinhole(w=64, h=48, **kw):
    kw.setdefault("vfov_deg", 60)
    return pf.Pinhole.from_degrees(w, h, **kw)


def field_of(cam):
    return pf.perspective_field(cam)


# -- latitude_colormap -----------------------------------------------------------------


def test_colormap_endpoints_and_midpoint():
    rgb = viz.latitude_colormap([-math.pi / 2, -math.pi / 4, 0.0, math.pi / 4, math.pi / 2])
    # matplotlib "seismic" control points (0,0,.3) (0,0,1) (1,1,1) (1,0,0) (.5,0,0), ×255
    # rounded half up.
    assert rgb.tolist() == [[0, 0, 77], [0, 0, 255], [255, 255, 255], [255, 0, 0], [128, 0, 0]]
    assert rgb.dtype == np.uint8


def test_colormap_blue_below_red_above_and_symmetric_in_the_middle():
    phi = np.linspace(0, math.pi / 4, 50)
    above, below = viz.latitude_colormap(phi), viz.latitude_colormap(-phi)
    # Between ±45° the map is symmetric under swapping red and blue.
    assert np.array_equal(above, below[:, ::-1])
    assert (above[1:, 0] == 255).all()
    assert (below[1:, 2] == 255).all()
    assert (np.diff(above[:, 1].astype(int)) <= 0).all()  # whiter toward the horizon


def test_colormap_is_within_one_level_of_the_piecewise_linear_map():
    # Independent route: the control points, interpolated by hand per segment.
    points = [
        (-90, (0, 0, 0.3)),
        (-45, (0, 0, 1)),
        (0, (1, 1, 1)),
        (45, (1, 0, 0)),
        (90, (0.5, 0, 0)),
    ]
    lat_deg = np.linspace(-90, 90, 20001)
    expected = np.empty((lat_deg.size, 3))
    for (d0, c0), (d1, c1) in itertools.pairwise(points):
        sel = (lat_deg >= d0) & (lat_deg <= d1)
        t = (lat_deg[sel] - d0) / (d1 - d0)
        expected[sel] = (1 - t)[:, None] * np.array(c0) + t[:, None] * np.array(c1)
    got = viz.latitude_colormap(np.radians(lat_deg)).astype(float)
    assert np.abs(got - 255 * expected).max() <= 1.0 + 1e-9


def test_colormap_shape_clipping_and_nan():
    lat = np.array([[np.nan, 10.0], [-10.0, 0.0]])
    rgb = viz.latitude_colormap(lat)
    assert rgb.shape == (2, 2, 3)
    assert rgb[0, 0].tolist() == [0, 0, 0]
    assert rgb[0, 1].tolist() == viz.latitude_colormap(math.pi / 2).tolist()
    assert rgb[1, 0].tolist() == viz.latitude_colormap(-math.pi / 2).tolist()
    assert viz.latitude_colormap(np.float32(0.0)).shape == (3,)


# -- draw_field ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "image",
    [
        np.zeros((48, 64), np.uint8),
        np.zeros((48, 64, 1), np.uint8),
        np.full((48, 64, 3), 200, np.uint8),
        np.full((48, 64, 4), 9, np.uint8),
        np.full((48, 64, 3), 60000, np.uint16),
        np.full((48, 64), 0.5, np.float32),
        np.full((48, 64, 3), 0.25, np.float64),
        None,
    ],
    ids=["grey", "grey1", "rgb", "rgba", "u16", "f32", "f64", "none"],
)
def test_draw_field_shape_dtype_and_inputs_untouched(image):
    field = field_of(pinhole(roll_deg=10, pitch_deg=20))
    before = None if image is None else image.copy()
    out = viz.draw_field(image, field)
    assert out.shape == (48, 64, 3)
    assert out.dtype == np.uint8
    if image is not None:
        assert np.array_equal(image, before)
        assert out is not image


def test_draw_field_float32_field_matches_float64():
    cam = pinhole(80, 60, roll_deg=-8, pitch_deg=12)
    image = np.full((60, 80, 3), 90, np.uint8)
    a = viz.draw_field(image, pf.perspective_field(cam))
    b = viz.draw_field(image, pf.perspective_field(cam, dtype=np.float32))
    # Same picture up to anti-aliasing of sub-pixel differences (float32 ~1e-7 rad).
    assert np.mean(np.abs(a.astype(int) - b.astype(int))) < 0.05


@pytest.mark.parametrize(("w", "h"), [(1, 1), (2, 3), (5, 1), (333, 17)])
def test_draw_field_any_size(w, h):
    field = field_of(pf.Pinhole(w, h, 10.0, 10.0, w / 2, h / 2, pitch=0.2))
    out = viz.draw_field(np.zeros((h, w)), field)
    assert out.shape == (h, w, 3)


def test_draw_field_grey_image_is_repeated_into_rgb():
    grey = np.arange(48 * 64, dtype=np.uint8).reshape(48, 64)
    field = field_of(pinhole())
    out = viz.draw_field(
        grey, field, overlay_alpha=0, length=0, contour_levels_deg=(), horizon=False
    )
    assert np.array_equal(out, np.repeat(grey[..., None], 3, axis=2))


def test_overlay_is_the_colormap_blend_on_valid_pixels_only():
    cam = pf.UnifiedSpherical(64, 48, fx=14, fy=14, cx=32, cy=24, xi=1.4, pitch=0.3)
    field = field_of(cam)
    assert not field.valid.all()
    assert field.valid.any()
    image = np.full((48, 64, 3), 100, np.uint8)
    out = viz.draw_field(
        image, field, overlay_alpha=0.5, length=0, contour_levels_deg=(), horizon=False
    )
    colours = viz.latitude_colormap(np.where(field.valid, field.latitude, 0)).astype(float)
    expected = 0.5 * 100 + 0.5 * colours
    v = field.valid
    # Rounded to the nearest level (OpenCV rounds halves to even: within 0.5 + 1e-9).
    assert np.abs(out[v] - expected[v]).max() <= 0.5 + 1e-9
    assert (out[~v] == 100).all()


def test_arrows_are_drawn_only_near_valid_grid_pixels():
    cam = pinhole(96, 64, roll_deg=15, pitch_deg=-10)
    full = field_of(cam)
    valid = full.valid.copy()
    valid[:, 48:] = False
    up = np.where(valid[..., None], full.up, np.nan)
    lat = np.where(valid, full.latitude, np.nan)
    field = pf.PerspectiveField(up, lat, valid)
    black = np.zeros((64, 96, 3), np.uint8)
    length, thickness = 10.0, 1
    out = viz.draw_field(
        black,
        field,
        spacing=12,
        length=length,
        overlay_alpha=0,
        contour_levels_deg=(),
        horizon=False,
        thickness=thickness,
        color=(0, 255, 0),
    )
    drawn = out.any(axis=-1)
    assert drawn[:, :48].sum() > 100
    assert (out[..., 0] == 0).all()
    assert (out[..., 2] == 0).all()
    # The last valid column is 47 (centre 47.5); an arrow reaches length/2 from its centre,
    # plus half the line width and one pixel of anti-aliasing.
    cols = np.nonzero(drawn.any(axis=0))[0]
    assert cols.max() + 0.5 <= 47.5 + length / 2 + thickness / 2 + 1.0


def test_no_valid_pixel_draws_no_arrow_nor_overlay():
    field = pf.PerspectiveField(
        np.full((20, 30, 2), np.nan), np.full((20, 30), np.nan), np.zeros((20, 30), bool)
    )
    image = np.full((20, 30, 3), 77, np.uint8)
    assert np.array_equal(viz.draw_field(image, field), image)


def test_arrow_points_along_the_up_vector():
    # One valid pixel whose up vector points right: the head sits right of the centre.
    for u, axis, sign in [((1.0, 0.0), 1, 1), ((0.0, -1.0), 0, -1), ((-1.0, 0.0), 1, -1)]:
        up = np.full((41, 41, 2), np.nan)
        lat = np.full((41, 41), np.nan)
        valid = np.zeros((41, 41), bool)
        up[20, 20], lat[20, 20], valid[20, 20] = u, 0.0, True
        field = pf.PerspectiveField(up, lat, valid)
        out = viz.draw_field(
            np.zeros((41, 41)),
            field,
            spacing=41,
            length=30,
            overlay_alpha=0,
            contour_levels_deg=(),
            horizon=False,
            thickness=1,
        )
        weight = out[..., 1].astype(float)
        ii, jj = np.indices(weight.shape)
        centroid = np.array([(weight * ii).sum(), (weight * jj).sum()]) / weight.sum()
        offset = centroid - 20.0
        assert sign * offset[axis] > 1.0, (u, offset)
        assert abs(offset[1 - axis]) < 0.5


def _distance_to_level(field, level):
    lat = field.latitude
    gy, gx = np.gradient(lat)
    return np.abs(lat - level) / np.hypot(gx, gy)


@pytest.mark.parametrize(
    ("roll_deg", "pitch_deg", "levels"),
    [(0, 0, (10.0,)), (20, 15, (0.0, 20.0)), (-35, -30, (-40.0, -10.0, 5.0))],
)
def test_contours_are_drawn_at_the_requested_levels(roll_deg, pitch_deg, levels):
    cam = pinhole(120, 90, vfov_deg=80, roll_deg=roll_deg, pitch_deg=pitch_deg)
    field = field_of(cam)
    grey = np.full((90, 120, 3), 128, np.uint8)
    out = viz.draw_field(
        grey,
        field,
        overlay_alpha=0,
        length=0,
        contour_levels_deg=levels,
        horizon=False,
        thickness=1,
        contour_color=(0, 0, 0),
    )
    drawn = (out != 128).any(axis=-1)
    distance = np.min([_distance_to_level(field, math.radians(v)) for v in levels], axis=0)
    # An anti-aliased 1-px line touches pixels whose centre is within ~1.2 px of it (the
    # gradient-based distance is first order: allow 2 px), and darkens every pixel whose
    # centre is within 0.3 px.
    assert drawn.any()
    assert (distance[drawn] <= 2.0).all()
    assert drawn[distance <= 0.3].all()


def test_horizon_is_emphasised():
    cam = pinhole(120, 90, vfov_deg=70, roll_deg=10, pitch_deg=5)
    field = field_of(cam)
    grey = np.full((90, 120, 3), 128, np.uint8)
    kw = {"overlay_alpha": 0, "length": 0, "thickness": 1, "contour_color": (0, 0, 0)}
    thin = viz.draw_field(grey, field, contour_levels_deg=(0.0,), horizon=False, **kw)
    thick = viz.draw_field(grey, field, contour_levels_deg=(0.0,), horizon=True, **kw)
    none = viz.draw_field(grey, field, contour_levels_deg=(), horizon=False, **kw)
    darkness = lambda im: (128 - im.astype(int)).sum()  # noqa: E731
    assert darkness(none) == 0
    assert darkness(thick) > 1.5 * darkness(thin) > 0
    only = viz.draw_field(grey, field, contour_levels_deg=(), horizon=True, **kw)
    assert np.array_equal(only, thick)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"overlay_alpha": 1.5}, "overlay_alpha"),
        ({"spacing": 0}, "spacing"),
        ({"length": -1}, "length"),
        ({"color": (0, 300, 0)}, "color"),
        ({"contour_levels_deg": (100,)}, "contour_levels_deg"),
        ({"thickness": 0}, "thickness"),
    ],
)
def test_draw_field_bad_options(kwargs, message):
    field = field_of(pinhole())
    with pytest.raises(pf.InvalidInputError, match=message):
        viz.draw_field(None, field, **kwargs)


def test_draw_field_bad_inputs():
    field = field_of(pinhole())
    with pytest.raises(pf.InvalidInputError, match="field has shape"):
        viz.draw_field(np.zeros((10, 10)), field)
    with pytest.raises(pf.InvalidInputError, match="image must have shape"):
        viz.draw_field(np.zeros((48, 64, 2)), field)
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        viz.draw_field(np.zeros((48, 64)), np.zeros((48, 64, 2)))
    with pytest.raises(pf.InvalidTypeError, match="uint8, uint16 or float"):
        viz.draw_field(np.zeros((48, 64), np.int32), field)


def test_to_rgb8_conversions():
    assert viz.to_rgb8(np.array([[0.0, 1.0, 2.0, -1.0, np.nan]]))[0, :, 0].tolist() == [
        0,
        255,
        255,
        0,
        0,
    ]
    assert viz.to_rgb8(np.array([[0, 65535, 257]], np.uint16))[0, :, 1].tolist() == [0, 255, 1]
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[..., 0] = 5
    assert viz.to_rgb8(rgba).shape == (2, 2, 3)


# -- draw_horizon, save_png, contact_sheet ------------------------------------------------


def test_draw_horizon_draws_along_the_exact_horizon():
    cam = pinhole(160, 120, vfov_deg=70, roll_deg=-12, pitch_deg=8)
    field = field_of(cam)
    black = np.zeros((120, 160, 3), np.uint8)
    for source in (cam, field):
        out = viz.draw_horizon(black, source, color=(255, 0, 0), thickness=1)
        drawn = out.any(axis=-1)
        assert drawn.sum() > 100
        distance = _distance_to_level(field, 0.0)
        assert (distance[drawn] <= 2.0).all()
    with pytest.raises(pf.InvalidInputError, match="camera is"):
        viz.draw_horizon(np.zeros((10, 10)), cam)
    with pytest.raises(pf.InvalidTypeError, match="camera_or_field"):
        viz.draw_horizon(black, "horizon")


def test_save_png_round_trip(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, (7, 9, 3), dtype=np.uint8)
    path = viz.save_png(tmp_path / "sub" / "x.png", rgb)
    assert path.exists()
    assert np.array_equal(pf.read_image(path), rgb)
    with pytest.raises(pf.InvalidInputError, match=r"\.png"):
        viz.save_png(tmp_path / "x.jpg", rgb)
    with pytest.raises(pf.InvalidTypeError, match="to_rgb8"):
        viz.save_png(tmp_path / "y.png", rgb.astype(float))


def test_contact_sheet_layout_and_labels():
    images = [np.full((20, 30, 3), 10 * k, np.uint8) for k in range(5)]
    images[4] = np.zeros((10, 12), np.float32)
    sheet = viz.contact_sheet(images, columns=2, gap=4)
    assert sheet.shape == (4 + 3 * (20 + 4), 4 + 2 * (30 + 4), 3)
    assert sheet.dtype == np.uint8
    assert (sheet[4:24, 4:34] == 0).all()  # the first image, top-left
    assert (sheet[4:24, 38:68] == 10).all()
    labelled = viz.contact_sheet(images, columns=2, gap=4, labels=[*list("abcd"), "e 10°"])
    assert labelled.shape[0] > sheet.shape[0]
    assert labelled.shape[1] == sheet.shape[1]
    label_band = labelled[24 + 4 : 24 + 4 + 5]
    assert (label_band != 255).any()  # some text was drawn under the first row
    with pytest.raises(pf.InvalidInputError, match="labels"):
        viz.contact_sheet(images, labels=["a"])
    with pytest.raises(pf.InvalidInputError, match="at least one"):
        viz.contact_sheet([])


def test_viz_is_a_submodule():
    assert pf.viz.draw_field is viz.draw_field


# -- legends -----------------------------------------------------------------------------

GREEN = (0, 255, 0)  # in neither the seismic nor the viridis map


def _bar_column(legend: np.ndarray) -> tuple[np.ndarray, int]:
    """The colours down the middle of the bar, between the top and bottom lines of its
    frame (a horizon mark included), and the row the bar starts at."""
    x = 4 + 3  # the bar starts 4 px in and is at least 10 px wide
    frame = np.flatnonzero((legend[:, x] == 60).all(axis=1))
    first, last = frame[0] + 1, frame[-1] - 1
    inside = legend[first : last + 1, x]
    assert not (inside == GREEN).all(axis=1).any()  # no background inside the frame
    return inside, first


def _nearest(colours: np.ndarray, table: np.ndarray, values: np.ndarray) -> np.ndarray:
    d = ((colours[:, None, :].astype(int) - table[None, :, :].astype(int)) ** 2).sum(-1)
    return values[d.argmin(axis=1)]


@pytest.mark.parametrize("height", [80, 240, 513])
def test_latitude_legend_shows_the_colormap_top_to_bottom(height):
    legend = viz.latitude_legend(height, background=GREEN)
    assert legend.dtype == np.uint8
    assert legend.shape[0] == height
    assert legend.shape[2] == 3
    bar, first = _bar_column(legend)
    n = bar.shape[0]
    dark = (bar == 60).all(axis=1)  # the horizon mark
    assert 1 <= dark.sum() <= 2
    # decode every bar row back to a latitude through the colour table (an independent
    # reading of the picture) and compare with the row's centre, +90° at the top
    lats = np.linspace(-90.0, 90.0, 3601)
    table = viz.latitude_colormap(np.radians(lats))
    decoded = _nearest(bar[~dark], table, lats)
    expected = (90.0 - (np.arange(n) + 0.5) / n * 180.0)[~dark]
    assert np.abs(decoded - expected).max() <= 0.5 + 180.0 / n
    horizon = (np.flatnonzero(dark).mean() + 0.5) / n * 180.0
    assert abs(90.0 - horizon) <= 180.0 / n + 0.5  # the mark sits at 0°
    assert first > 8  # the title is above the bar


def test_latitude_legend_labels_and_options():
    a = viz.latitude_legend(200)
    b = viz.latitude_legend(200, ticks_deg=(0,))
    assert a.shape[0] == b.shape[0] == 200
    assert not np.array_equal(a, b)
    right = a[:, 4 + 20 :]  # right of the bar: tick labels (black text on white)
    assert (right.min(axis=-1) < 100).sum() > 50
    dark = viz.latitude_legend(200, background=(0, 0, 0))
    assert (dark[:, 4 + 20 :].min(axis=-1) > 150).sum() > 50  # white text on black
    with pytest.raises(pf.InvalidInputError, match="height must be ≥"):
        viz.latitude_legend(30)
    with pytest.raises(pf.InvalidInputError, match=r"ticks_deg must lie in \[-90, 90\]"):
        viz.latitude_legend(200, ticks_deg=(100,))
    with pytest.raises(pf.InvalidInputError, match="background"):
        viz.latitude_legend(200, background=(0, 0, 300))


def test_error_colormap_is_viridis_with_black_nan():
    out = viz.error_colormap([0.0, 2.5, 5.0, 9.0, -1.0, np.nan], vmax=5.0)
    assert out.dtype == np.uint8
    assert out.shape == (6, 3)
    # matplotlib's viridis at 0 and 1 (OpenCV tabulates the same map)
    assert out[0].tolist() == [68, 1, 84]
    assert out[2].tolist() == [253, 231, 37]
    assert out[3].tolist() == out[2].tolist()  # clipped above vmax
    assert out[4].tolist() == out[0].tolist()  # and below 0
    assert out[5].tolist() == [0, 0, 0]
    grid = viz.error_colormap(np.linspace(0, 1, 12).reshape(3, 4), vmax=1.0)
    assert grid.shape == (3, 4, 3)
    with pytest.raises(pf.InvalidInputError, match="vmax must be > 0"):
        viz.error_colormap([1.0], vmax=0.0)


def test_error_legend_shows_zero_at_the_bottom_and_vmax_on_top():
    legend = viz.error_legend(160, 7.5, background=GREEN)
    bar, _ = _bar_column(legend)
    n = bar.shape[0]
    values = np.linspace(0.0, 7.5, 2001)
    decoded = _nearest(bar, viz.error_colormap(values, 7.5), values)
    expected = 7.5 - (np.arange(n) + 0.5) / n * 7.5
    assert np.abs(decoded - expected).max() <= 7.5 / 255 + 7.5 / n
    with pytest.raises(pf.InvalidInputError, match=r"ticks must lie in \[0, 7.5\]"):
        viz.error_legend(160, 7.5, ticks=(8.0,))
    with pytest.raises(pf.InvalidInputError, match="vmax must be > 0"):
        viz.error_legend(160, -1.0)


def test_with_legend_places_both_centred():
    image = np.full((50, 70, 3), 9, np.uint8)
    legend = np.full((30, 20, 3), 200, np.uint8)
    out = viz.with_legend(image, legend, gap=5)
    assert out.shape == (50, 70 + 5 + 20, 3)
    assert (out[:, :70] == 9).all()
    assert (out[10:40, 75:] == 200).all()
    assert (out[:10, 75:] == 255).all()
    assert (out[40:, 75:] == 255).all()
    tall = viz.with_legend(legend, image, gap=0)
    assert tall.shape == (50, 90, 3)
    assert (tall[10:40, :20] == 200).all()
    with pytest.raises(pf.InvalidInputError, match="gap"):
        viz.with_legend(image, legend, gap=-1)


# -- marching squares (private, used by draw_field and the horizon) ---------------------

finite = st.floats(-3, 3, allow_nan=False, allow_infinity=False)


@given(finite, finite, finite, finite, st.integers(2, 12), st.integers(2, 12))
def test_marching_squares_is_exact_for_linear_functions(a, b, c, level, m, n):
    # Linear interpolation along an edge is exact for a linear function: every endpoint
    # lies on the level set (independent check: evaluate the function there).
    xs = np.sort(np.random.default_rng(m * 13 + n).uniform(0, 10, n)) + np.arange(n)
    ys = np.arange(m, dtype=float) * 0.7
    values = a * xs[None, :] + b * ys[:, None] + c
    seg = contour_segments(values, level, xs, ys)
    p = seg.reshape(-1, 2)
    scale = 1 + abs(a) * 30 + abs(b) * 10 + abs(c)
    assert np.all(np.abs(a * p[:, 0] + b * p[:, 1] + c - level) <= 1e-12 * scale)
    # The level set of a linear function is one line: it crosses the grid's cells iff
    # some sample is above and some below.
    crosses = (values >= level).any() and (values < level).any()
    assert (seg.shape[0] > 0) == crosses
    if crosses:
        # The segments form a chain: interior endpoints are shared by exactly two segments.
        _, counts = np.unique(np.round(p, 9), axis=0, return_counts=True)
        assert (counts <= 2).all()
        assert (counts == 1).sum() == 2 or abs(a) + abs(b) == 0


def test_marching_squares_saddle_and_nan_cells():
    xs = ys = np.array([0.0, 1.0])
    # Top-left and bottom-right above, the others below; the centre mean decides.
    high_centre = np.array([[1.0, -0.5], [-0.5, 1.0]])
    low_centre = np.array([[0.5, -1.0], [-1.0, 0.5]])
    for values, cut_off in [(high_centre, "tr_bl"), (low_centre, "tl_br")]:
        seg = contour_segments(values, 0.0, xs, ys)
        assert seg.shape == (2, 2, 2)
        mids = seg.mean(axis=1)
        # Each segment separates one corner from the rest; its midpoint is near that corner.
        corners = {"tr_bl": [(1, 0), (0, 1)], "tl_br": [(0, 0), (1, 1)]}[cut_off]
        nearest = sorted(tuple(np.round(mids[k]).astype(int)) for k in range(2))
        assert nearest == sorted(corners)
    with_nan = np.array([[1.0, -1.0], [np.nan, -1.0]])
    assert contour_segments(with_nan, 0.0, xs, ys).shape == (0, 2, 2)


def test_candidate_cells_cover_every_crossed_cell():
    rng = np.random.default_rng(3)
    values = rng.normal(size=(30, 40))
    levels = [-1.0, 0.0, 0.7]
    i, j, low, high = candidate_cells(values, levels)
    for level in levels:
        full = contour_segments(values, level, np.arange(40.0), np.arange(30.0))
        shared = contour_segments(
            values, level, np.arange(40.0), np.arange(30.0), cells=(i, j, low, high)
        )
        assert np.array_equal(
            np.sort(full.reshape(-1), axis=0), np.sort(shared.reshape(-1), axis=0)
        )
