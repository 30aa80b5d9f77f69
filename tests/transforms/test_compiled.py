"""The compiled ``resample_field`` kernel (numba, ``pfields[fast]``) and the NumPy route.

Both are held against an exact float64 route written here: plain bilinear interpolation
at ``q = M⁻¹ p`` (taps of weight 0 not read, as OpenCV 5 does), the Jacobian from central
differences of the map, the validity from the documented rules (docs/transforms.md,
"Resampling fields"). Tolerances (rad):

- the kernel, float64 fields: latitude 1e-12, up 1e-8 (the finite-difference Jacobian);
- the kernel, float32 fields: 1e-6 against the exact route on the float64 field (float32
  inputs and arithmetic, the Jacobian's condition number ≤ 3 here);
- the NumPy route (OpenCV's float32 interpolation) for either dtype: the documented
  quantisation term, ``|∇f|/64`` per axis (OpenCV 4 quantises positions to 1/32 pixel;
  OpenCV 5 float32 does not, so it is slack there), plus 1e-6;
- the validity of both routes identical to the exact route's, except at pixels whose
  source lies within ``AMBIGUOUS`` pixels of the source's edge or of the line at infinity,
  within ``AMBIGUOUS`` of a whole pixel next to an invalid source pixel (whether the tap
  of weight ~0 is read), or whose interpolated up vector's length is within ``AMBIGUOUS``
  of ``MIN_UP_NORM``: rounding decides those (OpenCV computes its positions in its own
  arithmetic).

Then the fallbacks: ``PFIELDS_COMPILED=0``, numba missing, a kernel that fails to compile.
"""

from __future__ import annotations

import logging
import math
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
import pfields.transforms as transforms_package
from pfields import _compiled as compiled
from pfields import testing as pft
from pfields.transforms import Homography, Resize, Rotate, _warps
from pfields.transforms._warps import KERNELS, MIN_UP_NORM

#: Source positions this close (pixels) to an edge, and up lengths this close to the
#: threshold, may be valid in one route and not in another.
AMBIGUOUS = 1e-6
KERNEL64_LATITUDE, KERNEL64_UP = 1e-12, 1e-8
KERNEL32 = 1e-6
#: The grids that take a kernel by default (the module fixture lowers it to 0).
DEFAULT_MIN_PIXELS = compiled.MIN_PIXELS


@pytest.fixture(scope="module")
def kernels(any_grid_size):
    """This layer's kernels' module, for grids of any size (``tests/conftest.py``)."""
    return any_grid_size(KERNELS)


numpy_route = compiled.numpy_routes


def exact_route(
    field: pf.PerspectiveField, m: np.ndarray, size: tuple[int, int]
) -> tuple[pf.PerspectiveField, np.ndarray]:
    """The exact float64 resampling of a 2-D field, and the pixels rounding decides."""
    m = Homography(m, *size).matrix  # normalised as the transforms store it
    h, w = field.shape
    out_w, out_h = size
    lat = np.where(field.valid, field.latitude, np.nan).astype(np.float64)
    up = np.where(field.valid[..., None], field.up, np.nan).astype(np.float64)
    p = np.stack(np.meshgrid(np.arange(out_w) + 0.5, np.arange(out_h) + 0.5), axis=-1)
    ph = np.concatenate([p, np.ones((*p.shape[:-1], 1))], axis=-1)
    qh = ph @ np.linalg.inv(m).T
    front = qh[..., 2] > 0
    with np.errstate(all="ignore"):
        q = qh[..., :2] / qh[..., 2:] - 0.5  # OpenCV pixels: centres at integers
    limit = np.array([w - 1.0, h - 1.0])
    inside = front & np.all((q >= 0) & (q <= limit), axis=-1)
    margin = np.minimum(q, limit - q).min(axis=-1)
    ambiguous = (np.abs(margin) < AMBIGUOUS) | (np.abs(qh[..., 2]) < AMBIGUOUS)
    qc = np.where(inside[..., None], q, 0.0)
    base = np.floor(qc).astype(int)
    frac = qc - base
    values = np.zeros((out_h, out_w, 3))
    for dy in (0, 1):
        for dx in (0, 1):
            weight = (frac[..., 0] if dx else 1 - frac[..., 0]) * (
                frac[..., 1] if dy else 1 - frac[..., 1]
            )
            ix = np.minimum(base[..., 0] + dx, w - 1)
            iy = np.minimum(base[..., 1] + dy, h - 1)
            tap = np.concatenate([lat[iy, ix][..., None], up[iy, ix]], axis=-1)
            values += np.where(weight[..., None] > 0, weight[..., None] * tap, 0.0)
    # Near a whole pixel, rounding decides whether a neighbour of weight ~0 is read: that
    # matters where one of the 3 × 3 source pixels around it is invalid.
    whole = np.any((frac < AMBIGUOUS) | (frac > 1 - AMBIGUOUS), axis=-1)
    bad = np.pad(~field.valid, 1)
    bad3 = np.zeros((h, w), dtype=bool)
    for dy in range(3):
        for dx in range(3):
            bad3 |= bad[dy : dy + h, dx : dx + w]
    near = np.rint(qc).astype(int)
    ambiguous |= whole & bad3[np.minimum(near[..., 1], h - 1), np.minimum(near[..., 0], w - 1)]
    latitude, v = values[..., 0], values[..., 1:]
    length = np.hypot(v[..., 0], v[..., 1])
    ambiguous |= np.abs(length - MIN_UP_NORM) < AMBIGUOUS
    with np.errstate(invalid="ignore"):
        valid = inside & (length > MIN_UP_NORM)
    # The Jacobian of the forward map at q (pfields pixels), by central differences.
    transform = Homography(m, *size)
    e = 1e-3
    qp = np.where(valid[..., None], q + 0.5, 1.0)
    ex, ey = np.array([e, 0.0]), np.array([0.0, e])
    jx = (transform.points(qp + ex) - transform.points(qp - ex)) / (2 * e)
    jy = (transform.points(qp + ey) - transform.points(qp - ey)) / (2 * e)
    moved = jx * v[..., :1] + jy * v[..., 1:]
    with np.errstate(all="ignore"):
        moved /= np.hypot(moved[..., 0], moved[..., 1])[..., None]
    out = pf.PerspectiveField(
        np.where(valid[..., None], moved, np.nan),
        np.where(valid, np.clip(latitude, -math.pi / 2, math.pi / 2), np.nan),
        valid,
    )
    return out, ambiguous


def gradient_bound(field: pf.PerspectiveField) -> float:
    """``(|f_x| + |f_y|)/64`` of latitude and up angle, the largest over the field (rad)."""
    angle = np.unwrap(np.arctan2(field.up[..., 1], field.up[..., 0]))
    worst = 0.0
    for f in (field.latitude, angle):
        f = np.where(field.valid, f, np.nan)
        # An axis of one pixel is never interpolated along (its only position is 0).
        g = sum(np.abs(np.gradient(f, axis=a)) for a in (0, 1) if f.shape[a] > 1)
        g = np.asarray(g, dtype=np.float64)
        worst = max(worst, float(g[np.isfinite(g)].max(initial=0)) / 64)
    return worst


def check_against_exact(
    got: pf.PerspectiveField,
    exact: pf.PerspectiveField,
    ambiguous: np.ndarray,
    latitude_atol: float,
    up_atol: float,
) -> None:
    decided = ~ambiguous
    np.testing.assert_array_equal(got.valid[decided], exact.valid[decided])
    both = got.valid & exact.valid
    pft.assert_fields_close(got, exact, up_atol=up_atol, latitude_atol=latitude_atol, valid=both)
    # Invalid pixels hold NaN, valid ones a unit up vector.
    assert np.isnan(got.latitude[~got.valid]).all()
    assert np.isnan(got.up[~got.valid]).all()
    norm = np.hypot(got.up[..., 0], got.up[..., 1])[got.valid].astype(np.float64)
    assert np.abs(norm - 1).max(initial=0) <= 2.5 * np.finfo(got.dtype).eps


def check_case(
    field: pf.PerspectiveField, m: np.ndarray, size: tuple[int, int], up_scale: float = 1.0
) -> None:
    """The kernel (float64 and float32) and the NumPy route against the exact route."""
    exact, ambiguous = exact_route(field, m, size)
    t = Homography(m, *size)
    check_against_exact(t.field(field), exact, ambiguous, KERNEL64_LATITUDE, KERNEL64_UP * up_scale)
    check_against_exact(
        t.field(field.astype(np.float32)), exact, ambiguous, KERNEL32, KERNEL32 * up_scale
    )
    bound = gradient_bound(field) + 1e-6
    with numpy_route():
        for dtype in (np.float64, np.float32):
            reference = t.field(field.astype(dtype))
            assert reference.dtype == dtype
            check_against_exact(reference, exact, ambiguous, bound, 3 * bound * up_scale)


def camera_field(width: int, height: int, **kwargs: float) -> pf.PerspectiveField:
    cam = pf.Pinhole.from_degrees(width, height, **kwargs)
    return pf.perspective_field(cam)


@pytest.mark.parametrize(
    "m",
    [
        [[1.1, 0.1, -2.0], [0.05, 0.9, 1.0], [0.004, -0.006, 1.0]],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.03, 0.0, 1.0]],  # the line at infinity in view
        [[0.7, -0.2, 9.0], [0.25, 0.8, -3.0], [0.0, 0.0, 1.0]],  # affine
        [[2.3, 0.0, 0.0], [0.0, 1.7, 0.0], [0.0, 0.0, 1.0]],  # upscaling: the invalid ring
    ],
    ids=["perspective", "horizon", "affine", "scale"],
)
def test_both_routes_are_the_exact_route(kernels, m):
    field = camera_field(40, 30, vfov_deg=70, roll_deg=15, pitch_deg=20)
    exact, _ = exact_route(field, np.array(m), (36, 28))
    assert exact.valid.mean() > 0.1
    check_case(field, np.array(m), (36, 28))


@settings(max_examples=60, deadline=None)
@given(
    data=st.data(),
    width=st.integers(1, 40),
    height=st.integers(1, 40),
    strength=st.floats(0.0, 0.25),
    holes=st.integers(0, 4),
    roll=st.floats(-40, 40),
    pitch=st.floats(-30, 30),
)
def test_hypothesis_homographies(kernels, data, width, height, strength, holes, roll, pitch):
    """Drawn homographies and output sizes, with invalid source pixels."""
    field = camera_field(width, height, vfov_deg=60, roll_deg=roll, pitch_deg=pitch)
    if holes:
        rng = np.random.default_rng(data.draw(st.integers(0, 2**16)))
        valid = field.valid.copy()
        valid[rng.integers(0, height, holes), rng.integers(0, width, holes)] = False
        field = pf.PerspectiveField(field.up, field.latitude, valid)
    m = data.draw(pft.homographies(width, height, strength=strength))
    size = data.draw(st.tuples(st.integers(1, 48), st.integers(1, 48)))
    # The Jacobian's condition number grows with the strength: so does the up tolerance.
    check_case(field, m, size, up_scale=1.0 + 20 * strength)


def test_the_kernel_is_the_numpy_route_at_1080p():
    """The benchmark's case (the default MIN_PIXELS: 1080p takes the kernel)."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(0)
    field = camera_field(1920, 1080, vfov_deg=60, roll_deg=5, pitch_deg=10)
    t = Homography(pf.transforms.random_perspective(rng, 1920, 1080).matrix, 1920, 1080)
    for dtype in (np.float64, np.float32):
        source = field.astype(dtype)
        got = t.field(source)
        with numpy_route():
            reference = t.field(source)
        assert got.dtype == reference.dtype == dtype
        # The same pixels: none of this case's sources is within rounding of an edge.
        np.testing.assert_array_equal(got.valid, reference.valid)
        assert got.valid.mean() > 0.7
        # OpenCV's float32 interpolation against exact weights: 1080p fields are smooth
        # per pixel (a few 1e-4 rad a pixel), so the two agree to float32 rounding.
        pft.assert_fields_close(got, reference, up_atol=1e-6, latitude_atol=1e-6)


def test_whole_pixel_shifts_read_one_pixel_per_output(kernels):
    """Taps of weight 0 are not read (OpenCV 5's rule): a hole invalidates only its image."""
    field = camera_field(20, 16, vfov_deg=60)
    valid = field.valid.copy()
    valid[8, 10] = False
    holed = pf.PerspectiveField(field.up, field.latitude, valid)
    t = Homography(np.array([[1.0, 0, 2], [0, 1, 1], [0, 0, 1]]), 20, 16)
    got = t.field(holed)
    with numpy_route():
        reference = t.field(holed)
    np.testing.assert_array_equal(got.valid, reference.valid)
    assert not got.valid[9, 12]
    assert got.valid[1:, 2:].sum() == 15 * 18 - 1
    np.testing.assert_array_equal(got.latitude[1:, 2:], holed.latitude[:-1, :-2])


def test_resize_and_rotate_take_the_kernel(kernels, monkeypatch):
    calls = []
    original = kernels.resample_field
    monkeypatch.setattr(kernels, "resample_field", lambda *a: calls.append(original(*a)))
    field = camera_field(40, 30, vfov_deg=70, roll_deg=15, pitch_deg=20)
    for t in (Resize(23, 17), Rotate(0.3), Homography(np.eye(3), 40, 30)):
        got = t.field(field)
        with numpy_route():
            reference = t.field(field)
        both = got.valid & reference.valid
        assert (got.valid != reference.valid).mean() < 0.02
        pft.assert_fields_close(got, reference, up_atol=1e-3, latitude_atol=1e-3, valid=both)
    assert len(calls) == 3


def test_batches_take_the_kernel_per_field(kernels):
    fields = [camera_field(24, 18, vfov_deg=v, pitch_deg=5) for v in (40, 70)]
    batch = pf.PerspectiveField(
        np.stack([f.up for f in fields]), np.stack([f.latitude for f in fields])
    )
    t = Homography([[1.1, 0.1, -2.0], [0.05, 0.9, 1.0], [0.004, -0.006, 1.0]], 22, 18)
    out = t.field(batch)
    for i, f in enumerate(fields):
        pft.assert_fields_close(out[i], t.field(f), up_atol=0, latitude_atol=0)


# -- the switch and the fallbacks --------------------------------------------------------------

CASE = Homography([[1.1, 0.1, -2.0], [0.05, 0.9, 1.0], [0.004, -0.006, 1.0]], 36, 28)


def case_field() -> pf.PerspectiveField:
    return camera_field(40, 30, vfov_deg=70, roll_deg=15, pitch_deg=20).astype(np.float32)


def assert_numpy_route(got: pf.PerspectiveField, reference: pf.PerspectiveField) -> None:
    # Not bit for bit: two calls of the NumPy route itself can differ by an ulp (OpenCV's
    # warps split the rows into stripes by its threads, and a stripe's first row computes
    # its positions afresh).
    np.testing.assert_array_equal(got.valid, reference.valid)
    pft.assert_fields_close(got, reference, up_atol=3e-7, latitude_atol=3e-7)


def test_the_switch_selects_the_numpy_route(kernels, monkeypatch):
    calls = []
    original = kernels.resample_field
    monkeypatch.setattr(kernels, "resample_field", lambda *a: calls.append(original(*a)))
    CASE.field(case_field())
    assert len(calls) == 1
    monkeypatch.setenv(compiled.ENV, "0")
    assert KERNELS.module() is None
    CASE.field(case_field())
    assert len(calls) == 1


def test_small_grids_take_the_numpy_route(monkeypatch):
    pytest.importorskip("numba")
    module = KERNELS.module()
    assert module is not None
    calls = []
    original = module.resample_field
    monkeypatch.setattr(module, "resample_field", lambda *a: calls.append(original(*a)))
    monkeypatch.setattr(compiled, "MIN_PIXELS", DEFAULT_MIN_PIXELS)
    CASE.field(case_field())  # 36 × 28 < MIN_PIXELS
    assert not calls


@pytest.fixture
def no_numba(monkeypatch):
    """numba (and so the kernels' module) cannot be imported, as when it is not installed."""
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setitem(sys.modules, "pfields.transforms._compiled_kernels", None)
    monkeypatch.delattr(transforms_package, "_compiled_kernels", raising=False)
    monkeypatch.setattr(compiled, "MIN_PIXELS", 0)
    compiled._load.cache_clear()
    yield
    compiled._load.cache_clear()


def test_without_numba_the_numpy_route_runs_silently(no_numba, caplog):
    with numpy_route():
        reference = CASE.field(case_field())
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        assert KERNELS.module() is None
        fields = [CASE.field(case_field()) for _ in range(3)]
    for field in fields:
        assert_numpy_route(field, reference)
    assert len(caplog.records) == 1  # once, not per call
    assert "numba unavailable" in caplog.records[0].getMessage()


def test_a_kernel_that_fails_to_compile_falls_back_once(kernels, monkeypatch, caplog):
    monkeypatch.setattr(compiled, "_failed", [])

    def broken(*arguments: object) -> None:  # as numba's typing or lowering errors do
        raise RuntimeError("a kernel that does not compile")

    monkeypatch.setattr(kernels, "resample_field", broken)
    with numpy_route():
        reference = CASE.field(case_field())
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        fields = [CASE.field(case_field()) for _ in range(2)]
    for field in fields:
        assert_numpy_route(field, reference)
    assert len(compiled._failed) == 1
    assert KERNELS.module() is None  # not tried again in this process
    assert len(caplog.records) == 1
    monkeypatch.setattr(compiled, "_failed", [])


def test_the_numpy_route_runs_its_bands_on_the_kernels_threads(monkeypatch):
    """The NumPy route's row bands go through ``_compiled.run_bands``: the thread count
    the kernels use (``set_num_threads``), the same field on one thread and on two (OpenCV's
    float32 warp differs by an ulp from call to call: 3e-7)."""
    rng = np.random.default_rng(1)
    field = camera_field(1280, 720, vfov_deg=60, roll_deg=5, pitch_deg=10)
    t = Homography(pf.transforms.random_perspective(rng, 1280, 720).matrix, 1280, 720)
    seen: list[int] = []
    original = compiled.run_bands

    def counting(function, bands, *arguments):
        seen.append(min(compiled.get_num_threads(), len(bands)))
        original(function, bands, *arguments)

    monkeypatch.setattr(_warps, "run_bands", counting)
    results = []
    for count in (1, 2):
        compiled.set_num_threads(count)
        try:
            with numpy_route():
                results.append(t.field(field.astype(np.float32)))
        finally:
            compiled.set_num_threads(None)
    assert seen[0] == 1
    assert seen[-1] == 2
    np.testing.assert_array_equal(results[0].valid, results[1].valid)
    pft.assert_fields_close(results[0], results[1], up_atol=3e-7, latitude_atol=3e-7)
