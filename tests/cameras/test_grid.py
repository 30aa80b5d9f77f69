"""The grid fast paths (``Camera._fill_grid``) against the generic kernel, float64 and float32.

``perspective_field`` takes a model's grid fast path; ``perspective_at`` always the generic
per-point kernel (float64 unprojection, tangent, analytic derivative), the independent
route. Cameras are drawn wider than the laws draw them (fields of view up to 3.1 rad, the
unified model's ξ up to 3, strong homographies), the zenith and nadir in view included.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft

#: float64 fast paths equal the generic kernel to this (rad, up and latitude).
FLOAT64_ATOL = 1e-12
#: float32 fast paths equal the float64 generic kernel to this (rad): the bound the grid
#: paths state (the unified one's; measured ≤ 7.3e-6 over 10⁴ random cameras by
#: benchmarks/fields_accuracy.py, the others ≤ 2.3e-6).
FLOAT32_ATOL = 1e-5

WIDE = pft.cameras(
    models=("pinhole", "unified", "equirectangular"),
    max_size=40,
    vfov=(0.05, 3.1),
    pitch=(-math.pi / 2, math.pi / 2),
    principal_point=(-0.6, 0.6),
    parameters={"xi": (0.0, 3.0)},
)


@st.composite
def warped_pinholes(draw: st.DrawFn) -> pf.Warped:
    base = draw(pft.cameras(models=("pinhole",), max_size=40, vfov=(0.05, 2.8)))
    w, h = base.width, base.height
    small = st.floats(-0.4, 0.4, allow_nan=False)
    a, b, c, d = (draw(small) for _ in range(4))
    g = st.floats(-0.5, 0.5, allow_nan=False)
    matrix = np.array(
        [[1 + a, b, draw(small) * w], [c, 1 + d, draw(small) * h], [draw(g) / w, draw(g) / h, 1.0]]
    )
    return pf.Warped(base, matrix, w, h)


def generic(cam: pf.Camera) -> pf.PerspectiveField:
    return pf.perspective_at(cam, pf.conventions.pixel_centers(cam.width, cam.height))


def check_grid(cam: pf.Camera) -> None:
    reference = generic(cam)
    double = pf.perspective_field(cam)
    pft.assert_fields_close(double, reference, up_atol=FLOAT64_ATOL, latitude_atol=FLOAT64_ATOL)
    # A table model's first float32 field of a small image is computed in float64, the
    # second from the lift's table (_lift_table.table_for): both are checked.
    singles = [pf.perspective_field(cam, dtype=np.float32) for _ in range(2)]
    for single in singles:
        assert single.up.dtype == single.latitude.dtype == np.float32
        pft.assert_fields_close(single, reference, up_atol=FLOAT32_ATOL, latitude_atol=FLOAT32_ATOL)
    for field, unit in ((double, 1e-12), *((single, 1e-6) for single in singles)):
        v = field.valid
        assert np.isfinite(field.up[v]).all()
        assert np.isfinite(field.latitude[v]).all()
        assert np.isnan(field.up[~v]).all()
        assert np.isnan(field.latitude[~v]).all()
        norms = np.linalg.norm(field.up[v].astype(np.float64), axis=-1)
        np.testing.assert_allclose(norms, 1.0, atol=unit)


@given(cam=WIDE)
def test_grid_paths_equal_the_generic_kernel(cam):
    check_grid(cam)


@given(cam=WIDE, aspect=st.floats(1 / 16, 16))
def test_grid_paths_with_unequal_focal_lengths(cam, aspect):
    # Resized images: beyond a pixel aspect of MAX_ASPECT the paths compute in float64.
    check_grid(cam.replace(fy=cam.fy * aspect))


#: The lens models (their samplers keep the image inside 0.9 of the model's limit).
LENSES = pft.cameras(
    models=(
        "brown_conrady",
        "kannala_brandt",
        "fov",
        "division",
        "eucm",
        "double_sphere",
        "thin_prism_fisheye",
        "rad_tan_thin_prism_fisheye",
    ),
    max_size=40,
    vfov=(0.05, 3.1),
    pitch=(-math.pi / 2, math.pi / 2),
    principal_point=(-0.6, 0.6),
)


@given(cam=LENSES, aspect=st.sampled_from([1.0, 1.0, 0.7, 3.0, 6.0]))
def test_lens_grid_paths_equal_the_generic_kernel(cam, aspect):
    # float32 computes in float32 (radial models) within FLOAT32_ATOL, the validity mask
    # is the float64 one; the zenith and the nadir may be in view.
    check_grid(cam.replace(fy=cam.fy * aspect))


@pytest.mark.parametrize("pitch", [math.pi / 2, 1.3, 0.0, -math.pi / 2])
@pytest.mark.parametrize(
    "cam",
    [
        pf.KannalaBrandt.from_fov(60, 44, 3.0, k1=0.05, k2=-0.01, roll=0.3, cx=27.2),
        pf.FieldOfView.from_fov(60, 44, 3.5, omega=0.9, roll=0.3, cx=27.2),
        pf.Division.from_fov(60, 44, 1.4, k1=0.2, roll=0.3, cx=27.2),
        pf.EnhancedUnified.from_fov(60, 44, 3.4, alpha=0.65, beta=1.2, roll=0.3, cx=27.2),
        pf.DoubleSphere.from_fov(60, 44, 3.4, xi=-0.2, alpha=0.6, roll=0.3, cx=27.2),
        pf.BrownConrady.from_fov(60, 44, 1.8, k1=-0.25, k2=0.02, roll=0.3, cx=27.2),
    ],
    ids=lambda c: c.model,
)
def test_radial_grid_paths_up_to_their_limit(cam, pitch):
    # The image reaches (or crosses) the model's limit and the pole: the float32 path
    # leaves the pixels near both to the float64 kernel.
    check_grid(cam.replace(pitch=pitch))


@given(cam=warped_pinholes())
def test_warped_pinhole_grid_equals_the_generic_kernel(cam):
    check_grid(cam)


@given(
    xi=st.floats(0.0, 3.0),
    pitch=st.sampled_from([math.pi / 2, -math.pi / 2, 1.4, 0.0]),
    roll=st.floats(-math.pi, math.pi),
    fraction=st.floats(0.5, 0.99),
)
def test_unified_with_both_poles_near_the_view(xi, pitch, roll, fraction):
    # Fields of view up to the model's limit: the zenith, the nadir and, for ξ > 1, the
    # rim of the image circle in view.
    vfov = fraction * pf.UnifiedSpherical.max_vfov({"xi": xi})
    cam = pf.UnifiedSpherical.from_fov(36, 28, vfov, xi=xi, roll=roll, pitch=pitch, cx=17.3)
    check_grid(cam)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_equirectangular_rows_at_its_own_poles(dtype):
    # Row 0's centre is at latitude π/2 exactly: a level camera looks at the zenith along
    # the whole row (up undefined there).
    cam = pf.Equirectangular(16, 5, 16 / (2 * math.pi), 4 / math.pi, 8.0, 2.5)
    field = pf.perspective_field(cam, dtype=dtype)
    reference = generic(cam)
    assert not reference.valid[0].any()
    assert not reference.valid[-1].any()
    pft.assert_fields_close(field, reference, up_atol=FLOAT32_ATOL, latitude_atol=FLOAT32_ATOL)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_vanishing_point_pixel_is_invalid_in_every_dtype(dtype):
    base = pf.Pinhole(7, 5, 4.0, 4.0, 3.5, 2.5, pitch=math.pi / 2)
    for cam in (base, pf.Warped(base, np.eye(3), 7, 5)):
        field = pf.perspective_field(cam, dtype=dtype)
        assert not field.valid[2, 3]
        assert np.isnan(field.up[2, 3]).all()
        assert field.valid.sum() == 34


def test_the_fast_paths_leave_few_pixels_to_the_generic_kernel():
    # The fast paths must not quietly become the slow one.
    cams = [
        pf.Pinhole.from_degrees(320, 240, vfov_deg=60, roll_deg=10, pitch_deg=20),
        pf.UnifiedSpherical.from_fov(320, 180, 2.6, xi=0.9, roll=0.2, pitch=0.4),
        pf.Equirectangular.panorama(320, 160, roll=0.2, pitch=0.4),
        pf.Warped(pf.Pinhole.from_fov(320, 240, 1.0), np.eye(3) + 1e-4, 320, 240),
    ]
    for cam in cams:
        for dtype in (np.float32, np.float64):
            up = np.empty((cam.height, cam.width, 2), dtype=dtype)
            latitude = np.empty((cam.height, cam.width), dtype=dtype)
            valid = np.empty((cam.height, cam.width), dtype=bool)
            left = cam._fill_grid(up, latitude, valid)
            assert left is not None, (cam, dtype)
            assert left.dtype == np.intp
            assert left.size <= 8, (cam, dtype)


class Refined(pf.UnifiedSpherical):
    """A model whose grid path writes garbage and leaves every pixel to the generic kernel."""

    model = "refined-test"

    def _fill_grid(self, up, latitude, valid):
        up[...] = 7.0
        latitude[...] = 7.0
        valid[...] = True
        return np.arange(self.width * self.height)[::-1]


class Declined(pf.UnifiedSpherical):
    model = "declined-test"

    def _fill_grid(self, up, latitude, valid):
        return None


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_pixels_left_to_the_generic_kernel_are_recomputed(dtype):
    args = (33, 21, 10.0, 11.0, 15.0, 9.0, 1.4)
    kw = {"roll": 0.3, "pitch": 0.5}
    reference = pf.perspective_at(
        pf.UnifiedSpherical(*args, **kw), pf.conventions.pixel_centers(33, 21).astype(dtype)
    )
    for cls in (Refined, Declined):
        field = pf.perspective_field(cls(*args, **kw), dtype=dtype)
        assert field.dtype == dtype
        pft.assert_fields_close(field, reference, up_atol=0, latitude_atol=0)
