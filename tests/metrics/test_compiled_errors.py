"""The compiled per-pixel errors (``pfields.metrics._compiled_kernels``) against NumPy's.

The kernel repeats the NumPy route's operations in its order (no fastmath), so the up and
latitude errors are the same bits; here on random, adversarial (equal, antipodal,
perpendicular, nearly equal, zero-component, subnormal-angle) and hypothesis-drawn vectors
of float32 and float64 fields, through ``field_errors`` and ``apfd`` with invalid pixels
and masks, and the fallbacks (switch off, no numba, a failed kernel, mixed dtypes).
"""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import pfields as pf
import pfields.metrics as metrics_package
from pfields import _compiled as compiled
from pfields.metrics.per_pixel import KERNELS, _grid_errors


@pytest.fixture(scope="module")
def kernels(any_grid_size):
    """This layer's kernels' module, for grids of any size (``tests/conftest.py``)."""
    return any_grid_size(KERNELS)


numpy_route = compiled.numpy_routes


def both_routes(*arrays):
    with numpy_route():
        reference = _grid_errors(*arrays)
    return reference, _grid_errors(*arrays)


def assert_same_bits(reference, compiled_result):
    for want, got in zip(reference, compiled_result, strict=True):
        assert got.dtype == want.dtype == np.float64
        assert got.shape == want.shape
        assert np.array_equal(want.view(np.uint64), got.view(np.uint64))


def adversarial(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Angles of two up vectors: random, and every special difference and component."""
    a = rng.uniform(-np.pi, np.pi, n)
    d = rng.uniform(-np.pi, np.pi, n)
    special = np.array([0.0, np.pi, -np.pi, np.pi / 2, -np.pi / 2, np.pi / 4, 3 * np.pi / 4,
                        np.pi / 8, 1e-300, 1e-17, 1e-9, np.pi - 1e-9, np.pi - 1e-15,
                        np.arctan(np.tan(np.pi / 8)) + 1e-16, 5e-324])  # fmt: skip
    d[: special.size] = special
    d[special.size : 2 * special.size] = -special
    a[2 * special.size : 3 * special.size] = 0.0  # components 0 and ±1 exactly
    a[3 * special.size : 4 * special.size] = np.pi / 2
    return a, a + d


def vectors(angles: np.ndarray, dtype: type) -> np.ndarray:
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1).astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(48, 64), (3, 17, 5), (1000,)])
def test_the_compiled_errors_are_the_numpy_bits(kernels, dtype, shape):
    rng = np.random.default_rng(3)
    n = int(np.prod(shape))
    a, b = adversarial(n, rng)
    ua, ub = vectors(a, dtype).reshape(*shape, 2), vectors(b, dtype).reshape(*shape, 2)
    ub.reshape(-1, 2)[:8] = ua.reshape(-1, 2)[:8]  # identical vectors
    ub.reshape(-1, 2)[8:16] = -ua.reshape(-1, 2)[8:16]  # exactly antipodal
    la = rng.uniform(-np.pi / 2, np.pi / 2, shape).astype(dtype)
    lb = rng.uniform(-np.pi / 2, np.pi / 2, shape).astype(dtype)
    lb.reshape(-1)[:4] = la.reshape(-1)[:4]
    reference, result = both_routes(ua, ub, la, lb)
    assert_same_bits(reference, result)
    # and the reference is the angle: within 1e-15 relative + 1e-16 of np.arctan2's
    wa, wb = ua.astype(np.float64), ub.astype(np.float64)
    cross = wa[..., 0] * wb[..., 1] - wa[..., 1] * wb[..., 0]
    dot = wa[..., 0] * wb[..., 0] + wa[..., 1] * wb[..., 1]
    np.testing.assert_allclose(result[0], np.arctan2(np.abs(cross), dot), rtol=1e-15, atol=1e-16)


def unnormalised(dtype: type):
    finite = st.floats(-2.0, 2.0, allow_subnormal=True, width=np.dtype(dtype).itemsize * 8)
    return hnp.arrays(dtype, (7, 3, 2), elements=finite)


@settings(max_examples=60, deadline=None)
@given(data=st.data(), dtype=st.sampled_from([np.float32, np.float64]))
def test_any_finite_vectors_give_the_numpy_bits(data, dtype):
    # the kernel's arithmetic for any finite vectors (unit or not, zero, subnormal)
    pytest.importorskip("numba")
    ua, ub = data.draw(unnormalised(dtype)), data.draw(unnormalised(dtype))
    la = data.draw(hnp.arrays(dtype, (7, 3), elements=st.floats(-1.5, 1.5, width=ua.itemsize * 8)))
    lb = data.draw(hnp.arrays(dtype, (7, 3), elements=st.floats(-1.5, 1.5, width=ua.itemsize * 8)))
    size = compiled.MIN_PIXELS
    compiled.MIN_PIXELS = 0
    try:
        reference, result = both_routes(ua, ub, la, lb)
    finally:
        compiled.MIN_PIXELS = size
    assert_same_bits(reference, result)


def fields(dtype: type):
    gt_camera = pf.Pinhole.from_degrees(96, 64, vfov_deg=70, roll_deg=12, pitch_deg=-20)
    pred_camera = gt_camera.replace(roll=gt_camera.roll + 0.3, pitch=gt_camera.pitch - 0.2)
    gt = pf.perspective_field(gt_camera, dtype=dtype)
    pred = pf.perspective_field(pred_camera, dtype=dtype)
    valid = np.ones(gt.shape, dtype=bool)
    valid[5:9, 10:40] = False
    nan = np.where(valid[..., None], pred.up, np.nan)
    pred = pf.PerspectiveField(nan, np.where(valid, pred.latitude, np.nan), valid)
    return pred, gt


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_field_errors_and_apfd_are_the_numpy_routes(kernels, dtype, monkeypatch):
    calls = []
    real = kernels.errors

    def counted(*arguments):
        calls.append(arguments[:2])
        return real(*arguments)

    monkeypatch.setattr(kernels, "errors", counted)
    pred, gt = fields(dtype)
    mask = np.zeros(gt.shape, dtype=bool)
    mask[::3] = True
    for m in (None, mask):
        with numpy_route():
            want = pf.field_errors(pred, gt, mask=m, threshold_deg=1.0)
            want_apfd = pf.apfd(pred, gt, mask=m)
        got = pf.field_errors(pred, gt, mask=m, threshold_deg=1.0)
        assert got == want  # every summary number bit for bit
        assert np.array_equal(got.up_errors, want.up_errors)
        assert np.array_equal(got.latitude_errors, want.latitude_errors)
        assert not np.isnan(got.up_errors).any()
        assert pf.apfd(pred, gt, mask=m) == want_apfd
    assert calls == [(0, gt.shape[0])] * 4  # the kernel ran, over every row


def test_mixed_dtypes_and_small_grids_take_the_numpy_route(kernels, monkeypatch):
    def refuse(*arguments):
        raise AssertionError("the kernel ran")

    monkeypatch.setattr(kernels, "errors", refuse)
    pred, gt = fields(np.float32)
    gt64 = pf.PerspectiveField(gt.up.astype(np.float64), gt.latitude.astype(np.float64), gt.valid)
    pf.field_errors(pred, gt64)  # mixed: NumPy's passes
    monkeypatch.setattr(compiled, "MIN_PIXELS", gt.latitude.size + 1)
    pf.field_errors(pred, gt)  # below MIN_PIXELS
    assert not compiled._failed


def test_the_switch_selects_the_numpy_route(kernels, monkeypatch):
    def refuse(*arguments):
        raise AssertionError("the kernel ran")

    monkeypatch.setattr(kernels, "errors", refuse)
    pred, gt = fields(np.float64)
    with numpy_route():
        pf.field_errors(pred, gt)
    assert not compiled._failed


@pytest.fixture
def no_numba(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setitem(sys.modules, "pfields.metrics._compiled_kernels", None)
    monkeypatch.delattr(metrics_package, "_compiled_kernels", raising=False)
    compiled._load.cache_clear()
    size = compiled.MIN_PIXELS
    compiled.MIN_PIXELS = 0
    yield
    compiled.MIN_PIXELS = size
    compiled._load.cache_clear()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_without_numba_the_numpy_route_runs(no_numba, dtype):
    pred, gt = fields(dtype)
    assert KERNELS.module() is None
    with numpy_route():
        want = pf.field_errors(pred, gt)
    got = pf.field_errors(pred, gt)
    assert got == want
    assert np.array_equal(got.up_errors, want.up_errors)


def test_a_kernel_that_fails_falls_back_once(kernels, monkeypatch, caplog):
    monkeypatch.setattr(compiled, "_failed", [])

    def broken(*arguments):  # as numba's typing or lowering errors do
        raise RuntimeError("a kernel that does not compile")

    monkeypatch.setattr(kernels, "errors", broken)
    pred, gt = fields(np.float64)
    with numpy_route():
        want = pf.field_errors(pred, gt)
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        got = [pf.field_errors(pred, gt) for _ in range(2)]
    assert all(g == want and np.array_equal(g.up_errors, want.up_errors) for g in got)
    assert len(compiled._failed) == 1
    assert KERNELS.module() is None
    assert len(caplog.records) == 1
    monkeypatch.setattr(compiled, "_failed", [])
