"""Escapes the deep fuzz profile found, each kept as an explicit case (docs/reliability.md).

Every test here failed before its fix: a non-pfields exception, a warning, or a field
that broke its invariants.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from harness import field_problems

import pfields as pf
from pfields import transforms as tr


def _strict(function, *args, **kwargs):
    """Call with every warning an error (the fuzz harness's rule)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return function(*args, **kwargs)


@pytest.mark.parametrize("channels", [5, 7])
def test_area_resize_of_more_than_four_channels(channels):
    """cv2.resize with INTER_AREA at a non-integer scale refuses more than 4 channels."""
    image = np.arange(4 * 5 * channels, dtype=np.uint8).reshape(4, 5, channels)
    out = _strict(tr.Resize(4, 3).image, image, interpolation="area")
    assert out.shape == (3, 4, channels)
    for c in range(channels):  # chunked per 4 channels: the same as one channel at a time
        one = tr.Resize(4, 3).image(image[..., c], interpolation="area")
        np.testing.assert_array_equal(out[..., c], one)


def test_a_field_of_view_too_narrow_for_any_focal():
    """vfov = 5e-324 made tan(vfov / 2) zero: ZeroDivisionError from from_fov and sample."""
    for vfov in (5e-324, 1e-13):
        with pytest.raises(pf.InvalidInputError, match=r"too narrow.*FOCAL_LIMIT"):
            pf.Pinhole.from_fov(1, 4, vfov)
        with pytest.raises(pf.InvalidInputError, match="too narrow"):
            pf.Pinhole.sample(9, 9, vfov=vfov, roll=0.0, pitch=0.0, cx=4.5, cy=4.5)
    assert pf.Pinhole.from_fov(1, 4, 1e-11).fy == pytest.approx(4e11)


def test_an_infinitely_ill_conditioned_homography_is_refused_without_a_warning():
    """The condition number's division overflowed (RuntimeWarning) before the error."""
    cam = pf.FieldOfView(7, 10, 12.6, 12.6, 5.45, 5.0, omega=0.41)
    h = [[5e-324, 500.0, -2.3], [0.0637, 0.0, 0.0], [-0.0, -1e308, 1e-30]]
    with pytest.raises(pf.InvalidInputError, match="condition number in image units is inf"):
        _strict(pf.Warped, cam, h, 5, 4)


def test_apfd_of_zero_dimensional_fields():
    """The float32 up-angle route wrote into a NumPy scalar (TypeError) for 0-d fields."""
    a = pf.PerspectiveField(np.array([0.0, 1.0], np.float32), np.float32(0.1))
    b = pf.PerspectiveField(np.array([0.6, 0.8], np.float32), np.float32(0.2))
    for weight in (0.0, 0.5, 1.0):
        score = _strict(pf.apfd, a, b, up_weight=weight)
        assert 0.0 <= score <= 100.0
    assert float(pf.up_error(a, b)) == pytest.approx(math.atan2(0.6, 0.8), abs=1e-7)


def test_calibrate_refuses_a_loss_that_is_not_a_name():
    field = pf.perspective_field(pf.Pinhole.from_fov(5, 5, 1.0))
    with pytest.raises(pf.InvalidTypeError, match="loss must be one of"):
        pf.calibrate(field, loss=np.array([1.0, 2.0]))


def test_calibration_stays_inside_the_enforced_parameter_domain():
    """A fit that drove k2 to the domain's edge (PARAMETER_LIMIT) built a camera just
    beyond it in the vfov gradient's differences (InvalidInputError from calibrate)."""
    from pfields.calibration.problem import Problem
    from pfields.limits import PARAMETER_LIMIT

    fixed = {p.name: 0.0 for p in pf.BrownConrady.parameters if p.name not in ("k1", "k2")}
    problem = Problem(
        pf.BrownConrady, 5, 4, False, False, False, 2.5, 2.0, own=("k1", "k2"), fixed=fixed
    )
    low, high = problem.bounds()
    assert (low[-2:] == -PARAMETER_LIMIT).all()
    assert (high[-2:] == PARAMETER_LIMIT).all()
    theta = np.array([0.1, 0.2, math.log(3.0), 0.5, -PARAMETER_LIMIT - 0.08])
    camera = problem.camera(theta)
    assert (camera.k1, camera.k2) == (0.5, -PARAMETER_LIMIT)
    assert problem.camera(-theta).k2 == PARAMETER_LIMIT


def test_double_sphere_domain_and_radius():
    """xi = 1 lifts every pixel with m_z < 0 to the backward axis, and far pixels of an
    unbounded image (alpha ≤ 1/2) crowd against the limit: grid and pointwise fields
    disagreed (DoubleSphere(2, 5, 1, 1, 0, 0, xi=1, alpha=0.5); fy = 1e-5 px)."""
    with pytest.raises(pf.InvalidInputError, match="xi must lie in"):
        pf.DoubleSphere(2, 5, 1.0, 1.0, 0.0, 0.0, xi=1.0, alpha=0.5)
    for cam in (
        pf.DoubleSphere(2, 5, 1.0, 1.0, 0.0, 0.0, xi=0.99, alpha=0.5),
        pf.DoubleSphere(1, 1, 1.0, 1e-5, 0.5, 0.5, xi=-0.25, alpha=0.5),
        pf.DoubleSphere(8, 8, 10.0, 10.0, -9000.0, 3.0, xi=-0.25, alpha=0.5, roll=0.3),
    ):
        grid = _strict(pf.perspective_field, cam)
        assert field_problems(grid) == []
        xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        at = pf.perspective_at(cam, np.stack([xs, ys], axis=-1))
        np.testing.assert_array_equal(at.valid, grid.valid)
        same = grid.valid
        cross = at.up[..., 0] * grid.up[..., 1] - at.up[..., 1] * grid.up[..., 0]
        dot = (at.up * grid.up).sum(-1)
        assert (np.abs(np.arctan2(cross, dot))[same] <= 1e-9).all(), cam
        np.testing.assert_allclose(at.latitude[same], grid.latitude[same], atol=1e-9)


def test_progress_takes_only_a_bool_for_enabled():
    """An empty array as ``enabled`` reached ``if enabled`` (ValueError: ambiguous truth)."""
    import io

    from pfields.runner import Progress

    for enabled in (np.zeros((2, 0)), 1, "yes", None):
        with pytest.raises(pf.InvalidTypeError, match="enabled must be True or False"):
            Progress(3, io.StringIO(), enabled)
    Progress(3, io.StringIO(), np.bool_(True)).advance(3)


def test_sample_cameras_checks_its_ranges_by_type():
    """``roll_range or default`` on an array (ambiguous truth), ``dict(nan)`` (TypeError)."""
    rng = np.random.default_rng(0)
    with pytest.raises(pf.PFieldsError, match="roll_range"):
        pf.sample_cameras(3, rng, roll_range=np.zeros((2, 0)))
    with pytest.raises(pf.InvalidTypeError, match="parameter_ranges must be a mapping"):
        pf.sample_cameras(3, rng, parameter_ranges=math.nan)
    cams = pf.sample_cameras(2, rng, roll_range=np.array([0.1, 0.2]))
    assert all(0.1 <= c.roll <= 0.2 for c in cams)


def test_save_field_needs_a_file_name(tmp_path):
    """``save_field('.')``: pathlib's ValueError (an empty name)."""
    field = pf.perspective_field(pf.Pinhole.from_fov(2, 2, 1.0))
    for path in (".", "/", tmp_path.as_posix() + "/.."):
        with pytest.raises(pf.InvalidInputError, match="path must name a file"):
            pf.save_field(path, field)
    again = pf.load_field(pf.save_field(tmp_path / "f", field))
    np.testing.assert_array_equal(again.latitude, field.latitude)


def test_random_perspective_bounds_its_scale():
    """σ near the float range overflowed the normal draw (RuntimeWarning in the modulo)."""
    with pytest.raises(pf.InvalidInputError, match="high ≤ 1000"):
        pf.transforms.random_perspective(0, 7, 11, (1e-17, 1.7976931348623157e308))
    assert _strict(pf.transforms.random_perspective, 0, 7, 11, (0.0, 1000.0)).matrix.shape == (3, 3)
    # A negative zero above zero ("high - low < 0" from NumPy's uniform).
    flat = pf.transforms.random_perspective(16777217, 1, 1, (np.float32(0.0), np.float32(-0.0)))
    assert flat.matrix.shape == (3, 3)


def test_pictures_refuse_what_they_cannot_draw():
    """A contact sheet of 27 GiB (MemoryError), a tiny vmax (overflow warning), a title
    that is not text (AttributeError), a 1-D or 0-d image to write (IndexError)."""
    tiles = [np.zeros((6, 6), np.float32)] * 2
    with pytest.raises(pf.InvalidInputError, match="MAX_SIZE"):
        pf.viz.contact_sheet(tiles, gap=40000)
    with pytest.raises(pf.InvalidInputError, match="font_scale must be > 0"):
        pf.viz.contact_sheet(tiles, font_scale=-1.0)
    colours = _strict(pf.viz.error_colormap, np.float32(5.9e16), 1e-300)
    assert colours.tolist() == [253, 231, 37]
    with pytest.raises(pf.InvalidTypeError, match="title must be a str"):
        pf.viz.error_legend(8, 180.0, title=1e-289)
    for image in (np.zeros(5, np.uint8), np.array(1.5)):
        with pytest.raises(pf.InvalidInputError, match="image must have shape"):
            pf.write_image("out.png", image)


def test_float32_division_field_near_the_backward_axis():
    """k1 = −180 takes the image's rays to within 1e-3 rad of the backward axis, where the
    float32 grid path was 6e-5 rad off the float64 field (bound: 1e-5)."""
    cam = pf.Division(4, 5, 1.0, 1.0, 1.9396608421268535, 0.0, k1=-180.0, pitch=0.5120478227)
    f64 = pf.perspective_field(cam)
    f32 = _strict(pf.perspective_field, cam, dtype=np.float32)
    np.testing.assert_array_equal(f32.valid, f64.valid)
    up32 = f32.up.astype(np.float64)
    cross = up32[..., 0] * f64.up[..., 1] - up32[..., 1] * f64.up[..., 0]
    assert np.abs(np.arcsin(cross[f64.valid])).max() <= 1e-5
    assert np.abs(f32.latitude.astype(np.float64) - f64.latitude)[f64.valid].max() <= 1e-5


def test_the_vfov_gradient_stays_inside_the_focal_domain():
    """A fit at FOCAL_LIMIT stepped beyond it in the vfov gradient's central difference
    (InvalidInputError from calibrate); at a bound the difference is one-sided now."""
    from pfields.calibration import calibration_for
    from pfields.calibration.problem import Problem
    from pfields.limits import FOCAL_LIMIT

    problem = Problem(pf.DoubleSphere, 2, 2, False, False, False, 1.0, 1.0, own=("xi", "alpha"))
    theta = np.array([0.1, 0.2, math.log(FOCAL_LIMIT), -0.2, 0.5])
    grad = calibration_for(pf.DoubleSphere).vfov_gradient(problem, theta)
    assert np.isfinite(grad).all()
    # vfov ≈ H / f at this focal, so d vfov / d log f ≈ −H / f.
    assert grad[2] == pytest.approx(-2.0 / FOCAL_LIMIT, rel=1e-3)


@pytest.mark.parametrize(
    "cam",
    [
        pf.FieldOfView(7, 8, 64.2, 1.08e-4, -0.001, 0.0, omega=5.2e-159, roll=-1.08, pitch=0.6),
        pf.UnifiedSpherical(6, 5, 1e8, 0.7, 0.0, 2.2e-16, xi=492784.0315, roll=2e-8),
    ],
    ids=["fov, omega 5e-159", "unified, xi 5e5"],
)
def test_unprojected_rays_are_unit_to_rounding(cam):
    """Accurate components, a norm 1e-10 to 6e-8 off 1 (the FOV model as ω → 0, pixels
    1e5 focal lengths out; the unified model at ξ = 5e5)."""
    xs = np.linspace(-12.0, 18.0, 301)
    ys = np.concatenate([np.linspace(-1e-5, 1e-5, 21), np.linspace(-10.0, 15.0, 101)])
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    rays, valid = cam.unproject(grid)
    assert valid.sum() > 100
    assert np.abs(np.linalg.norm(rays[valid], axis=-1) - 1).max() <= 1e-12
