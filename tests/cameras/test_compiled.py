"""The compiled kernels (numba: ``pfields._compiled``) against the NumPy routes.

Each kernel replaces a NumPy route that stays the reference (``PFIELDS_COMPILED=0``):

- the projective field (pinhole, warped pinhole): float64 equal to the NumPy route to
  1e-14 rad, float32 within the grid paths' float32 bound of the float64 field, the
  validity identical; the kernels' ``atan2`` against NumPy's;
- the Brown–Conrady undistortion maps: the float32 tables are the float64 projection
  rounded once (within half a float32 ulp, + 1e-9 px), one ulp from OpenCV's table at
  most, the validity identical to the route with OpenCV's table;
- the Kannala–Brandt undistortion maps: the float64 projection rounded once, the validity
  the NumPy route's (float32 tables) except within 1e-3 px of the image's edge.

Each on one thread and in bands of rows on two and three (``Kernels.run_rows``): the same
bits for every thread count. Then the threads (the count, the bands, a failing band, a
forked child after the parent's pool ran), the switch, the fallback without numba or when a
kernel fails to compile, and the disk cache's fallback where numba finds no writable place
for it. The kernels compile once per signature and process (and load from numba's cache
afterwards).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import multiprocessing
import os
import shutil
import subprocess
import sys
import textwrap
import threading
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import pfields as pf
import pfields.cameras as cameras_package
from pfields import _compiled as compiled
from pfields import testing as pft
from pfields.cameras._grid import KERNELS
from pfields.errors import InvalidInputError, InvalidTypeError

#: float64: the compiled field equals the NumPy route to this (rad).
FLOAT64_ATOL = 1e-14
#: float32 fields are within this of the float64 field (rad): docs/fields.md's bound.
FLOAT32_ATOL = 1e-5
SRC = Path(__file__).resolve().parents[2] / "src"
#: The thread counts every kernel is run on (bands of rows, any grid split).
THREADS = (1, 2, 3)


@pytest.fixture(scope="module")
def kernels(any_grid_size):
    """This layer's kernels' module, for grids of any size (``tests/conftest.py``)."""
    return any_grid_size(KERNELS)


numpy_route = compiled.numpy_routes


@contextlib.contextmanager
def on_threads(count: int) -> Iterator[None]:
    """The kernels on ``count`` threads for the block, in bands however small the grid."""
    size = compiled.MIN_BAND_VALUES
    compiled.set_num_threads(count)
    compiled.MIN_BAND_VALUES = 0
    try:
        yield
    finally:
        compiled.set_num_threads(None)
        compiled.MIN_BAND_VALUES = size


def assert_same_bits(a: object, b: object) -> None:
    """Fields or tuples of arrays with the same bits (NaN where NaN)."""
    if isinstance(a, pf.PerspectiveField):
        a, b = (a.up, a.latitude, a.valid), (b.up, b.latitude, b.valid)
    for x, y in zip(a, b, strict=True):
        assert x.dtype == y.dtype
        np.testing.assert_array_equal(x.view(np.uint8), y.view(np.uint8))


def up_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a.astype(np.float64), b.astype(np.float64)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.abs(np.arctan2(cross, (a * b).sum(axis=-1)))


# -- the projective field ----------------------------------------------------------------------

PINHOLES = pft.cameras(
    models=("pinhole",),
    min_size=1,
    max_size=48,
    vfov=(0.05, 3.1),
    pitch=(-math.pi / 2, math.pi / 2),
    principal_point=(-0.6, 0.6),
)


@st.composite
def projective_cameras(draw: st.DrawFn) -> pf.Camera:
    """Pinholes (the zenith or nadir in view included, unequal focals) and warped ones."""
    cam = draw(PINHOLES)
    cam = cam.replace(fy=cam.fx * draw(st.floats(1 / 8, 8)))
    if draw(st.booleans()):
        w, h = cam.width, cam.height
        small = st.floats(-0.4, 0.4)
        a, b, c, d, e, f = (draw(small) for _ in range(6))
        g = st.floats(-0.5, 0.5)
        matrix = np.array([[1 + a, b, e * w], [c, 1 + d, f * h], [draw(g) / w, draw(g) / h, 1.0]])
        cam = pf.Warped(cam, matrix, w, h)
    return cam


def check_projective(cam: pf.Camera, counts: tuple[int, ...] = THREADS) -> None:
    """Both dtypes of the compiled route against the NumPy route (module docstring), on
    each of ``counts`` threads with the same bits."""
    fields = []
    for count in counts:
        with on_threads(count):
            fields.append((pf.perspective_field(cam), pf.perspective_field(cam, dtype=np.float32)))
    for other in fields[1:]:
        for got, first in zip(other, fields[0], strict=True):
            assert_same_bits(got, first)
    fast64, fast32 = fields[0]
    with numpy_route():
        reference = pf.perspective_field(cam)
        reference32 = pf.perspective_field(cam, dtype=np.float32)
    assert fast32.up.dtype == fast32.latitude.dtype == np.float32
    pft.assert_fields_close(fast64, reference, up_atol=FLOAT64_ATOL, latitude_atol=FLOAT64_ATOL)
    pft.assert_fields_close(fast32, reference, up_atol=FLOAT32_ATOL, latitude_atol=FLOAT32_ATOL)
    np.testing.assert_array_equal(fast32.valid, reference32.valid)
    for field, unit in ((fast64, 1e-14), (fast32, 1e-6)):
        v = field.valid
        assert np.isnan(field.up[~v]).all()
        assert np.isnan(field.latitude[~v]).all()
        norms = np.linalg.norm(field.up[v].astype(np.float64), axis=-1)
        np.testing.assert_allclose(norms, 1.0, atol=unit)


@given(cam=projective_cameras())
@example(cam=pf.Pinhole.from_degrees(40, 30, vfov_deg=90, pitch_deg=90))  # the zenith
@example(cam=pf.Pinhole.from_degrees(40, 30, vfov_deg=90, pitch_deg=-90, roll_deg=30))
@example(cam=pf.Pinhole.from_degrees(1, 1, vfov_deg=60))
def test_the_compiled_projective_field_is_the_numpy_route(kernels, cam):
    check_projective(cam)


@pytest.mark.parametrize("count", [1, 2])
@pytest.mark.parametrize(
    "cam",
    [
        pf.Pinhole.from_degrees(1920, 1080, vfov_deg=60, roll_deg=10, pitch_deg=20, cx=864),
        pf.Pinhole.from_degrees(1920, 1080, vfov_deg=100, roll_deg=-30, pitch_deg=75),
        pf.Warped(
            pf.Pinhole.from_degrees(1920, 1080, vfov_deg=60, roll_deg=10, pitch_deg=20),
            np.array([[1.0, 0.05, 3.0], [0.02, 0.95, 2.0], [2e-5, 1e-5, 1.0]]),
            1920,
            1080,
        ),
    ],
    ids=["benchmark", "zenith in view", "warped"],
)
def test_the_compiled_projective_field_at_1080p(kernels, cam, count):
    check_projective(cam, counts=(count,))


def atan2_of(dtype: type) -> object:
    """The kernels' ``atan2`` (``x ≥ 0``) over arrays, compiled here (one signature)."""
    import numba

    from pfields._numba import atan2_nonnegative_x

    @numba.njit
    def run(y, x, out):  # pragma: no cover - compiled
        for k in range(y.size):
            out[k] = atan2_nonnegative_x(y[k], x[k])

    def call(y: np.ndarray, x: np.ndarray) -> np.ndarray:
        out = np.empty_like(y.astype(dtype))
        run(y.astype(dtype), x.astype(dtype), out)
        return out

    return call


@pytest.mark.parametrize(("dtype", "bound"), [(np.float64, 4.5e-16), (np.float32, 3e-7)])
def test_the_kernels_atan2_is_numpys(kernels, dtype, bound):
    """Every magnitude and both signs of ``y``, ``x ≥ 0``: float64 within two ulps of π/2
    (against NumPy's float64, itself within one), float32 within _fastmath's 3e-7."""
    rng = np.random.default_rng(31)
    n = 200_000
    y = rng.standard_normal(n) * 10.0 ** rng.uniform(-30, 30, n)
    x = np.abs(rng.standard_normal(n)) * 10.0 ** rng.uniform(-30, 30, n)
    near = np.abs(rng.standard_normal(n))  # |y| ≈ x, and ≈ tan(π/8) x: the branches' edges
    y = np.concatenate(
        [y, near * (1 + 1e-9 * rng.standard_normal(n)), near * math.tan(math.pi / 8)]
    )
    x = np.concatenate([x, near, near])
    y = np.concatenate([y, [0.0, -0.0, 1.0, -1.0, 0.0]])
    x = np.concatenate([x, [0.0, 0.0, 0.0, 0.0, 1.0]])
    if dtype == np.float32:  # inputs that float32 holds
        y, x = y.astype(np.float32).astype(np.float64), x.astype(np.float32).astype(np.float64)
        keep = np.isfinite(y) & np.isfinite(x)
        y, x = y[keep], x[keep]
    got = atan2_of(dtype)(y, x)
    assert got.dtype == dtype
    assert np.abs(got.astype(np.float64) - np.arctan2(y, x)).max() <= bound
    np.testing.assert_array_equal(np.signbit(got[-5:-3]), [False, True])


# -- the undistortion maps ---------------------------------------------------------------------


@st.composite
def brown_conrady_maps(draw: st.DrawFn) -> tuple[pf.BrownConrady, pf.Pinhole]:
    """A Brown–Conrady lens with any of its 12 coefficients, and a pinhole target of its
    orientation whose field of view reaches beyond the image or the fold, or not."""
    w, h = draw(st.integers(2, 64)), draw(st.integers(2, 64))
    f = draw(st.floats(0.4, 2.0)) * max(w, h)
    coefficient = {
        "k1": (-0.4, 0.2),
        "k2": (-0.05, 0.05),
        "p1": (-3e-3, 3e-3),
        "p2": (-3e-3, 3e-3),
        "k3": (-0.01, 0.01),
        "k4": (-0.05, 0.05),
        "k5": (-0.01, 0.01),
        "k6": (-0.01, 0.01),
        "s1": (-1e-3, 1e-3),
        "s2": (-1e-3, 1e-3),
        "s3": (-1e-3, 1e-3),
        "s4": (-1e-3, 1e-3),
    }
    used = draw(st.sets(st.sampled_from(sorted(coefficient))))
    lens = pf.BrownConrady(
        w,
        h,
        f,
        f * draw(st.floats(0.8, 1.25)),
        w * draw(st.floats(0.3, 0.7)),
        h * draw(st.floats(0.3, 0.7)),
        **{n: draw(st.floats(*coefficient[n])) for n in used},
        roll=draw(st.floats(-math.pi, math.pi)),
        pitch=draw(st.floats(-1.4, 1.4)),
    )
    target = pf.undistorted(lens)
    scale = draw(st.floats(0.3, 1.5))
    target = target.replace(
        width=draw(st.integers(1, 64)),
        height=draw(st.integers(1, 64)),
        fx=target.fx * scale,
        fy=target.fy * scale * draw(st.floats(0.8, 1.25)),
    )
    return lens, target.replace(cx=target.width * draw(st.floats(0.2, 0.8)))


def float64_pixels(lens: pf.Camera, target: pf.Camera) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's pixels of the target's pixel centres, float64, by the generic projection."""
    sx, sy, sz, _ = target._world_directions(np.eye(3), 0, target.height)
    with np.errstate(all="ignore"):
        x, y, _ = lens._project_c(sx, sy, sz)
    return x - 0.5, y - 0.5


def lens_block(lens: pf.Camera, target: pf.Camera) -> tuple[np.ndarray, np.ndarray, object]:
    px, py = np.empty((2, target.height, target.width), np.float32)
    valid = lens._pinhole_pixels(target, 0, target.height, px, py)
    return px, py, valid


def check_maps(
    lens: pf.BrownConrady, target: pf.Pinhole, counts: tuple[int, ...] = THREADS
) -> None:
    blocks = []
    for count in counts:
        with on_threads(count):
            blocks.append(lens_block(lens, target))
    px, py, valid = blocks[0]
    for other in blocks[1:]:
        if valid is None:
            assert other[2] is None
        else:
            assert_same_bits(other, blocks[0])
    with numpy_route():
        cv_x, cv_y, cv_valid = lens_block(lens, target)  # OpenCV's table, pfields' validity
    if cv_valid is None:  # no fast path (a radial-only rational factor): none compiled
        assert valid is None
        return
    np.testing.assert_array_equal(valid, cv_valid)
    x, y = float64_pixels(lens, target)
    v = valid
    for table, exact, opencv in ((px, x, cv_x), (py, y, cv_y)):
        half_ulp = np.spacing(np.abs(table[v])) / 2
        assert (np.abs(table[v] - exact[v]) <= half_ulp + 1e-9).all()
        assert (np.abs(table[v] - opencv[v]) <= 2 * half_ulp).all()
        assert np.isfinite(table[v]).all()


@given(maps=brown_conrady_maps())
def test_the_compiled_maps_are_the_numpy_route(kernels, maps):
    pytest.importorskip("cv2")
    check_maps(*maps)


@pytest.mark.parametrize("count", [1, 2])
def test_the_compiled_maps_at_720p(kernels, count):
    """The benchmark's lens and a wide pinhole beyond its fold and its image."""
    pytest.importorskip("cv2")
    lens = pf.BrownConrady.from_fov(1280, 720, 1.2, k1=-0.1, k2=0.01, p1=1e-3, p2=-1e-3)
    check_maps(lens, pf.undistorted(lens), counts=(count,))
    wide = pf.undistorted(lens, vfov=math.radians(150), width=1000, height=800)
    _, _, valid = lens_block(lens, wide)
    assert 0.05 < valid.mean() < 0.95
    check_maps(lens, wide, counts=(count,))


@st.composite
def kannala_brandt_maps(draw: st.DrawFn) -> tuple[pf.KannalaBrandt, pf.Pinhole]:
    """A Kannala–Brandt lens (any of its 4 coefficients, folds inside the view included)
    and a pinhole target of its orientation, wider or narrower than the image."""
    w, h = draw(st.integers(2, 64)), draw(st.integers(2, 64))
    f = draw(st.floats(0.3, 1.0)) * max(w, h)
    ranges = {"k1": (-0.3, 0.1), "k2": (-0.05, 0.05), "k3": (-0.01, 0.01), "k4": (-3e-3, 3e-3)}
    used = draw(st.sets(st.sampled_from(sorted(ranges))))
    lens = pf.KannalaBrandt(
        w,
        h,
        f,
        f * draw(st.floats(0.8, 1.25)),
        w * draw(st.floats(0.3, 0.7)),
        h * draw(st.floats(0.3, 0.7)),
        **{n: draw(st.floats(*ranges[n])) for n in used},
        roll=draw(st.floats(-math.pi, math.pi)),
        pitch=draw(st.floats(-1.4, 1.4)),
    )
    target = pf.undistorted(lens)
    scale = draw(st.floats(0.1, 1.5))
    target = target.replace(
        width=draw(st.integers(1, 64)),
        height=draw(st.integers(1, 64)),
        fx=target.fx * scale,
        fy=target.fy * scale * draw(st.floats(0.8, 1.25)),
    )
    return lens, target.replace(cx=target.width * draw(st.floats(0.2, 0.8)))


def check_fisheye_maps(
    lens: pf.KannalaBrandt, target: pf.Pinhole, counts: tuple[int, ...] = THREADS
) -> None:
    """The compiled tables within half a float32 ulp of the float64 projection (+ 1e-9
    px), the same bits on every thread count; the validity the NumPy route's (float32
    tables, ~1e-4 px from float64) except where a table lies within 1e-3 px of the image's
    edge, and the fold's part of it exactly the NumPy route's."""
    blocks = []
    for count in counts:
        with on_threads(count):
            blocks.append(lens_block(lens, target))
    for other in blocks[1:]:
        assert_same_bits(other, blocks[0])
    px, py, valid = blocks[0]
    with numpy_route():
        np_x, np_y, np_valid = lens_block(lens, target)
    lo, w, h = -0.5, lens.width - 0.5, lens.height - 0.5
    with np.errstate(invalid="ignore"):
        near = np.zeros(px.shape, dtype=bool)
        for table, top in ((np_x, w), (np_y, h)):
            near |= (np.abs(table - lo) < 1e-3) | (np.abs(table - top) < 1e-3)
    np.testing.assert_array_equal(valid[~near], np_valid[~near])
    x, y = float64_pixels(lens, target)
    v = valid
    for table, exact in ((px, x), (py, y)):
        assert np.isfinite(table[v]).all()
        half_ulp = np.spacing(np.abs(table[v])) / 2
        assert (np.abs(table[v] - exact[v]) <= half_ulp + 1e-9).all()


@given(maps=kannala_brandt_maps())
@example(maps=(pf.KannalaBrandt(40, 30, 12.0, 12.0, 20.0, 15.0, k1=-0.3), None))
def test_the_compiled_fisheye_maps_are_the_float64_projection(kernels, maps):
    lens, target = maps
    if target is None:  # a fold inside the view: the rim's pixels invalid
        target = pf.undistorted(lens, vfov=math.radians(170))
        assert lens.fold_radius < math.pi / 2
        assert not lens_block(lens, target)[2].all()
    check_fisheye_maps(lens, target)


@pytest.mark.parametrize("count", [1, 2])
def test_the_compiled_fisheye_maps_at_720p(kernels, count):
    """The benchmark's fisheye (150° vertical), and a wide pinhole beyond its image."""
    lens = pf.KannalaBrandt.from_fov(
        1280, 720, math.radians(150), k1=0.03, k2=-0.005, k3=1e-3, k4=-1e-4
    )
    check_fisheye_maps(lens, pf.undistorted(lens), counts=(count,))
    wide = pf.undistorted(lens, vfov=math.radians(170), width=1000, height=800)
    _, _, valid = lens_block(lens, wide)
    assert 0.05 < valid.mean() < 0.95
    check_fisheye_maps(lens, wide, counts=(count,))


# -- the threads -------------------------------------------------------------------------------

BENCHMARK_LENS = pf.BrownConrady.from_fov(1280, 720, 1.2, k1=-0.1, k2=0.01, p1=1e-3, p2=-1e-3)


def recording(kernels: object, name: str, monkeypatch: pytest.MonkeyPatch) -> list[tuple]:
    """Record each band ``kernels.name`` runs: ``(start, stop, thread)``."""
    bands: list[tuple] = []
    original = getattr(kernels, name)

    def run(start: int, stop: int, *arguments: object) -> None:
        bands.append((start, stop, threading.get_ident()))
        original(start, stop, *arguments)

    monkeypatch.setattr(kernels, name, run)
    return bands


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_bits_are_the_same_on_1_2_and_3_threads(kernels, monkeypatch, dtype):
    """The 1080p field and the 720p maps (through the fold and the image's edge) in 1, 2
    and 3 bands of rows, the first on the calling thread and the others on the pool's:
    bit for bit the same."""
    cam = pf.Pinhole.from_degrees(1920, 1080, vfov_deg=60, roll_deg=10, pitch_deg=20, cx=864)
    wide = pf.undistorted(BENCHMARK_LENS, vfov=math.radians(150), width=1000, height=801)
    field_bands = recording(kernels, "projective_field", monkeypatch)
    map_bands = recording(kernels, "distortion_tables", monkeypatch)
    results = []
    for count in THREADS:
        field_bands.clear()
        map_bands.clear()
        compiled.set_num_threads(count)
        try:
            field = pf.perspective_field(cam, dtype=dtype)
            block = lens_block(BENCHMARK_LENS, wide)
        finally:
            compiled.set_num_threads(None)
        # the field runs on the calling thread alone (``_projective``: into new outputs
        # two bands fault their pages in at once), the maps in ``count`` bands
        assert [b[:2] for b in field_bands] == [(0, 1080)]
        assert field_bands[0][2] == threading.get_ident()
        for bands, rows in ((map_bands, 801),):
            edges = [rows * k // count for k in range(count + 1)]
            assert sorted(b[:2] for b in bands) == list(itertools.pairwise(edges))
            caller = [b for b in bands if b[2] == threading.get_ident()]
            assert [b[:2] for b in caller] == [(0, edges[1])]  # the first band, here
            # the others on the pool's count − 1 threads (one may take two bands)
            assert min(1, count - 1) <= len({b[2] for b in bands}) - 1 <= count - 1
        results.append((field, block))
    for field, block in results[1:]:
        assert_same_bits(field, results[0][0])
        assert_same_bits(block, results[0][1])


def test_the_thread_count(kernels, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    has_affinity = hasattr(os, "sched_getaffinity")  # Linux
    cpus = len(os.sched_getaffinity(0)) if has_affinity else os.cpu_count() or 1
    assert compiled.get_num_threads() == cpus
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert compiled.get_num_threads() == 1
    monkeypatch.setenv("OMP_NUM_THREADS", str(cpus + 5))  # no more than the CPUs
    assert compiled.get_num_threads() == cpus
    monkeypatch.setenv("OMP_NUM_THREADS", "two")  # not a count: ignored
    assert compiled.get_num_threads() == cpus
    try:
        compiled.set_num_threads(3)
        assert compiled.get_num_threads() == 3  # the setting wins over the CPUs and the variable
        compiled.set_num_threads(np.int64(2))
        assert compiled.get_num_threads() == 2
    finally:
        compiled.set_num_threads(None)
    assert compiled.get_num_threads() == cpus
    bad = [
        (0, InvalidInputError),
        (compiled.MAX_THREADS + 1, InvalidInputError),
        (1.5, InvalidTypeError),
        (True, InvalidTypeError),
        ("2", InvalidTypeError),
    ]
    for value, error in bad:
        with pytest.raises(error, match="count"):
            compiled.set_num_threads(value)
    assert compiled.get_num_threads() == cpus


def test_small_grids_run_in_one_band_on_the_calling_thread(kernels, monkeypatch):
    bands = recording(kernels, "projective_field", monkeypatch)
    compiled.set_num_threads(2)
    try:
        pf.perspective_field(camera())  # 64 × 48 × 2 values: below MIN_BAND_VALUES
    finally:
        compiled.set_num_threads(None)
    assert bands == [(0, 48, threading.get_ident())]


def test_a_failing_band_falls_back_after_every_band_stopped(kernels, monkeypatch):
    """The calling thread's band fails at once; the other band still runs to its end
    before the NumPy route overwrites the outputs."""
    monkeypatch.setattr(compiled, "_failed", [])
    original = kernels.distortion_tables
    finished = []

    def first_band_fails(start: int, stop: int, *arguments: object) -> None:
        if start == 0:
            raise RuntimeError("a kernel that does not compile")
        original(start, stop, *arguments)
        finished.append(stop)

    monkeypatch.setattr(kernels, "distortion_tables", first_band_fails)
    target = pf.undistorted(BENCHMARK_LENS, vfov=math.radians(150), width=1000, height=801)
    with numpy_route():
        reference = lens_block(BENCHMARK_LENS, target)
    compiled.set_num_threads(2)
    try:
        block = lens_block(BENCHMARK_LENS, target)
    finally:
        compiled.set_num_threads(None)
    assert finished == [801]
    assert_same_bits(block, reference)
    assert len(compiled._failed) == 1
    monkeypatch.setattr(compiled, "_failed", [])


def test_python_threads_may_call_the_kernels_at_once(kernels):
    """Four Python threads, each running the maps and the field in bands on 2 and on 3
    threads (the pool replaced by a larger one meanwhile): every result the same bits."""
    from concurrent.futures import ThreadPoolExecutor

    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=70, roll_deg=5, pitch_deg=40)
    target = pf.undistorted(BENCHMARK_LENS)

    def work(count: int) -> tuple[object, ...]:
        compiled.set_num_threads(count)  # the process's setting: the counts interleave
        return (lens_block(BENCHMARK_LENS, target), pf.perspective_field(cam))

    with on_threads(1):
        expected = work(1)
    with on_threads(2), ThreadPoolExecutor(4) as callers:
        results = list(callers.map(work, [2, 3] * 4))
    for block, field in results:
        assert_same_bits(block, expected[0])
        assert_same_bits(field, expected[1])
    assert not compiled._failed


def _child(expected: tuple[np.ndarray, ...], count: int) -> None:
    """In a forked child: the kernels on ``count`` threads; exit 0 when the bits match."""
    compiled.set_num_threads(count)
    block = lens_block(BENCHMARK_LENS, pf.undistorted(BENCHMARK_LENS))
    same = all(
        np.array_equal(a.view(np.uint8), b.view(np.uint8))
        for a, b in zip(block, expected, strict=True)
    )
    os._exit(0 if same else 3)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork() is POSIX")
def test_a_forked_child_runs_the_kernels_after_the_parents_pool_did(kernels):
    """The parent's pool has run bands (its threads idle); a child forked then (the
    'fork' context, as dataset workers and users' multiprocessing do) runs the kernels on
    one and on two threads and exits: no hang, the same bits. The parent's kernels run
    again afterwards."""
    compiled.set_num_threads(2)
    try:
        expected = lens_block(BENCHMARK_LENS, pf.undistorted(BENCHMARK_LENS))
        assert compiled._pool is not None  # the parent's pool ran the second band
        context = multiprocessing.get_context("fork")
        for count in (1, 2):
            child = context.Process(target=_child, args=(expected, count))
            child.start()
            child.join(timeout=300)
            if child.exitcode is None:
                child.kill()
                child.join()
                pytest.fail(f"the forked child on {count} threads hung")
            assert child.exitcode == 0
        again = lens_block(BENCHMARK_LENS, pf.undistorted(BENCHMARK_LENS))
    finally:
        compiled.set_num_threads(None)
    assert_same_bits(again, expected)


@given(
    bound=st.floats(-1e6, 1e6) | st.integers(-(2**24), 2**24).map(lambda n: n - 0.5),
    steps=st.integers(-3, 3),
)
def test_the_kernels_float32_bounds_decide_as_the_float64_ones(bound, steps):
    """For every float32 ``p`` (here the float32 values around ``bound``):
    ``p ≥ bound`` ⇔ ``p ≥ at_least(bound)`` and ``p ≤ bound`` ⇔ ``p ≤ at_most(bound)``."""
    from pfields.cameras._distortion_grid import _float32_at_least, _float32_at_most

    p = np.float32(bound)
    for _ in range(abs(steps)):
        p = np.nextafter(p, np.float32(math.copysign(np.inf, steps)))
    lo, hi = _float32_at_least(bound), _float32_at_most(bound)
    assert lo.dtype == hi.dtype == np.float32
    assert (float(p) >= bound) == bool(p >= lo)
    assert (float(p) <= bound) == bool(p <= hi)


# -- the switch and the fallbacks --------------------------------------------------------------


def camera() -> pf.Pinhole:
    return pf.Pinhole.from_degrees(64, 48, vfov_deg=70, roll_deg=10, pitch_deg=30, cx=30)


def test_the_switch_selects_the_numpy_route(kernels, monkeypatch):
    calls = []
    original = kernels.projective_field
    monkeypatch.setattr(kernels, "projective_field", lambda *a: calls.append(original(*a)))
    pf.perspective_field(camera())
    assert len(calls) == 1
    monkeypatch.setenv(compiled.ENV, "0")
    assert KERNELS.module() is None
    pf.perspective_field(camera())
    assert len(calls) == 1


def test_outputs_that_are_not_contiguous_take_the_numpy_route(kernels, monkeypatch):
    from pfields.cameras._projective import fill_projective

    calls = []
    original = kernels.projective_field
    monkeypatch.setattr(kernels, "projective_field", lambda *a: calls.append(original(*a)))
    cam = camera()
    h, w = cam.height, cam.width

    def fill(up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        latitude, valid = np.empty((h, w)), np.empty((h, w), dtype=bool)
        fill_projective(cam._ray_matrix(), cam.up_direction, up, latitude, valid)
        return up, latitude, valid

    strided = fill(np.empty((h, w, 3))[..., :2])
    assert not calls
    fill(np.empty((h, w, 2)))
    assert len(calls) == 1  # the same call with contiguous outputs takes the kernel
    with numpy_route():
        reference = fill(np.empty((h, w, 2)))
    for got, want in zip(strided, reference, strict=True):
        np.testing.assert_array_equal(got, want)  # the NumPy route's own bits
    assert not compiled._failed


def fresh_load():
    compiled._load.cache_clear()


@pytest.fixture
def no_numba(monkeypatch):
    """numba (and so the kernels' module) cannot be imported, as when it is not installed."""
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setitem(sys.modules, "pfields.cameras._compiled_kernels", None)
    monkeypatch.delattr(cameras_package, "_compiled_kernels", raising=False)
    fresh_load()
    yield
    fresh_load()


def test_without_numba_the_numpy_route_runs_silently(no_numba, caplog):
    with numpy_route():
        reference = pf.perspective_field(camera(), dtype=np.float32)
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__), warnings.catch_warnings():
        warnings.simplefilter("error")
        assert KERNELS.module() is None
        fields = [pf.perspective_field(camera(), dtype=np.float32) for _ in range(3)]
    for field in fields:
        np.testing.assert_array_equal(field.up, reference.up)
        np.testing.assert_array_equal(field.latitude, reference.latitude)
    assert len(caplog.records) == 1  # once, not per call
    assert "numba unavailable" in caplog.records[0].getMessage()


def test_a_kernel_that_fails_to_compile_falls_back_once(kernels, monkeypatch, caplog):
    monkeypatch.setattr(compiled, "_failed", [])

    def broken(*arguments: object) -> None:  # as numba's typing or lowering errors do
        raise RuntimeError("a kernel that does not compile")

    monkeypatch.setattr(kernels, "projective_field", broken)
    with numpy_route():
        reference = pf.perspective_field(camera())
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        fields = [pf.perspective_field(camera()) for _ in range(2)]
    for field in fields:
        np.testing.assert_array_equal(field.up, reference.up)
        np.testing.assert_array_equal(field.latitude, reference.latitude)
    assert len(compiled._failed) == 1
    assert KERNELS.module() is None  # not tried again in this process
    assert len(caplog.records) == 1
    monkeypatch.setattr(compiled, "_failed", [])


def run_python(code: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def test_import_pfields_and_small_grids_do_not_import_numba():
    """``import pfields``, and fields and maps below ``MIN_PIXELS``: no numba loaded."""
    out = run_python(
        """
        import sys, numpy as np, pfields as pf
        from pfields import _compiled
        print("numba" in sys.modules, "llvmlite" in sys.modules)
        side = int(_compiled.MIN_PIXELS**0.5) - 1
        pf.perspective_field(pf.Pinhole.from_degrees(side, side, vfov_deg=60), dtype=np.float32)
        lens = pf.BrownConrady.from_fov(side, side, 1.2, k1=-0.1, p1=1e-3)
        pf.reproject_maps(lens, pf.undistorted(lens))
        print("numba" in sys.modules)
        """,
        {**os.environ, "PYTHONPATH": str(SRC)},
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False", "False"]


def test_grids_below_min_pixels_take_the_numpy_route(kernels, monkeypatch):
    monkeypatch.setattr(compiled, "MIN_PIXELS", 64 * 48 + 1)
    calls = []
    monkeypatch.setattr(kernels, "projective_field", lambda *a: calls.append(a))
    with numpy_route():
        reference = pf.perspective_field(camera(), dtype=np.float32)
    field = pf.perspective_field(camera(), dtype=np.float32)
    assert not calls
    np.testing.assert_array_equal(field.latitude, reference.latitude)
    monkeypatch.setattr(compiled, "MIN_PIXELS", 64 * 48)
    assert KERNELS.use(64 * 48)


@pytest.mark.slow
def test_no_writable_cache_compiles_in_memory(kernels, tmp_path):
    """A copy of pfields where numba can write no cache (its ``__pycache__`` a file, the
    user cache under a file; as a read-only site-packages and home): the kernels still
    compile and run, with nothing on stderr."""
    package = tmp_path / "site" / "pfields"
    shutil.copytree(SRC / "pfields", package, ignore=shutil.ignore_patterns("__pycache__"))
    (package / "cameras" / "__pycache__").write_text("not a directory")
    blocker = tmp_path / "blocker"
    blocker.write_text("not a directory")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(
        PYTHONPATH=str(tmp_path / "site"),
        PYTHONDONTWRITEBYTECODE="1",
        XDG_CACHE_HOME=str(blocker / "cache"),
        HOME=str(blocker / "home"),
    )
    env.pop(compiled.ENV, None)
    out = run_python(
        """
        import os, numpy as np, pfields as pf
        from pfields import _compiled
        from pfields.cameras._grid import KERNELS
        assert pf.__file__.startswith(os.environ["PYTHONPATH"]), pf.__file__
        _compiled.MIN_PIXELS = 0
        cam = pf.Pinhole.from_degrees(32, 24, vfov_deg=60, pitch_deg=20)
        fast = pf.perspective_field(cam, dtype=np.float32)
        assert KERNELS.module() is not None and not _compiled._failed, _compiled._failed
        os.environ[_compiled.ENV] = "0"
        reference = pf.perspective_field(cam, dtype=np.float32)
        assert np.array_equal(fast.valid, reference.valid)
        assert np.abs(fast.latitude - reference.latitude).max() < 1e-6
        print("ok")
        """,
        env,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
    assert out.stderr == ""
    assert not any(p.suffix in (".nbi", ".nbc") for p in tmp_path.rglob("*"))


def test_run_bands_deals_every_band_once_to_the_threads():
    """``run_bands`` (the kernels' and the NumPy routes' bands): each band exactly once,
    band ``k`` in share ``k mod n`` (the caller's the first), none on a pool at one thread;
    a failing band raises after every other band has ended."""
    bands = [(k, k + 1) for k in range(7)]
    for count in (1, 2, 3):
        calls: list[tuple[int, int, int, str]] = []
        lock = threading.Lock()

        def record(start: int, stop: int, tag: str, calls=calls, lock=lock) -> None:
            with lock:
                calls.append((start, stop, threading.get_ident(), tag))

        compiled.set_num_threads(count)
        try:
            compiled.run_bands(record, bands, "x")
        finally:
            compiled.set_num_threads(None)
        assert sorted(c[:2] for c in calls) == bands
        assert {c[3] for c in calls} == {"x"}
        owner = {c[0]: c[2] for c in calls}
        assert all(owner[k] == threading.get_ident() for k in range(0, 7, count))
        # A pool thread may run two shares one after the other: at most ``count`` threads,
        # the caller and (from two threads on) the pool.
        assert min(count, 2) <= len(set(owner.values())) <= count
        assert all(owner[k] == owner[k % count] for k in range(7))
    ended = []

    def fails_first(start: int, stop: int) -> None:
        if start == 0:
            raise RuntimeError("band 0")
        ended.append(start)

    compiled.set_num_threads(2)
    try:
        with pytest.raises(RuntimeError, match="band 0"):
            compiled.run_bands(fails_first, bands)
    finally:
        compiled.set_num_threads(None)
    assert sorted(ended) == [1, 3, 5]  # the other thread's bands ran to their end
