"""``pfields evaluate`` loads the compiled kernel only for a job it repays (the same output)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields import _compiled, evaluation
from pfields.metrics import per_pixel


@pytest.fixture
def pairs(tmp_path):
    """Six float64 pairs of 40×30 and six float32 ones, one of each malformed."""
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    rng = np.random.default_rng(1)
    for k in range(12):
        dtype = np.float64 if k < 6 else np.float32
        g = pf.Pinhole.from_degrees(40, 30, vfov_deg=60, roll_deg=rng.uniform(-9, 9))
        p = g.replace(roll=g.roll + 0.01 * k, pitch=g.pitch - 0.02)
        pf.save_field(gt / f"v{k:02d}.npz", pf.perspective_field(g, dtype=dtype), camera=g)
        pf.save_field(pred / f"v{k:02d}.npz", pf.perspective_field(p, dtype=dtype))
    (pred / "v09.npz").write_bytes(b"PK\x03\x04 truncated zip")
    return pred, gt


def test_the_kernel_is_chosen_by_the_job_s_pixels(pairs, monkeypatch):
    pred, gt = pairs
    listed = evaluation._pairs(pred, gt)[0]
    pixels = len(listed) * 40 * 30  # the first prediction's 40×30, times the pairs
    monkeypatch.delitem(sys.modules, "numba", raising=False)  # as in a fresh process
    monkeypatch.setattr(evaluation, "KERNEL_MIN_PIXELS", pixels)
    assert evaluation._kernel_repays(listed, 1, False)
    assert not evaluation._kernel_repays(listed, 2, False)  # half a job a process
    monkeypatch.setattr(evaluation, "KERNEL_MIN_PIXELS", pixels + 1)
    assert not evaluation._kernel_repays(listed, 1, False)
    assert evaluation._kernel_repays(listed, 1, True)  # an executor given: the kernels' rule
    assert not evaluation._kernel_repays(listed[9:10], 1, False)  # the first is unreadable
    assert not evaluation._kernel_repays([], 1, False)


def test_numba_already_imported_takes_the_kernel(pairs, monkeypatch):
    pred, gt = pairs
    listed = evaluation._pairs(pred, gt)[0]
    monkeypatch.setitem(sys.modules, "numba", sys.modules.get("numba", sys))
    assert evaluation._kernel_repays(listed[:1], 1, False)
    assert not evaluation._kernel_repays(listed[:1], 2, False)


@pytest.mark.parametrize("threads", [1, 2])
def test_the_same_output_with_and_without_the_kernel(pairs, monkeypatch, threads):
    if per_pixel.KERNELS.module() is None:
        pytest.skip("numba not installed: one route only")
    pred, gt = pairs
    monkeypatch.setattr(_compiled, "MIN_PIXELS", 0)  # these small grids take the kernel
    calls = []
    real = per_pixel._grid_errors

    def spy(*arguments):
        calls.append(arguments[4])
        return real(*arguments)

    monkeypatch.setattr(per_pixel, "_grid_errors", spy)
    results = {}
    for bound in (0, 1 << 62):
        monkeypatch.setattr(evaluation, "KERNEL_MIN_PIXELS", bound)
        monkeypatch.delitem(sys.modules, "numba", raising=False)
        calls.clear()
        results[bound] = evaluation.evaluate_paths(pred, gt, protocol="pooled", threads=threads)
        assert set(calls) == {bound == 0}  # every pair by the kernel, or none
    kernel, numpy_route = results.values()
    assert kernel.to_json(5.0, "pooled") == numpy_route.to_json(5.0, "pooled")
    assert kernel.failures == numpy_route.failures
    assert "v09.npz" in kernel.failures
    for name, errors in kernel.errors.items():
        assert np.array_equal(errors.up_errors, numpy_route.errors[name].up_errors)
        assert np.array_equal(errors.latitude_errors, numpy_route.errors[name].latitude_errors)


def test_a_small_job_does_not_import_numba(tmp_path):
    # one pair of a grid that takes the kernel in a call of its own (MIN_PIXELS)
    camera = pf.Pinhole.from_degrees(1024, 512, vfov_deg=60, roll_deg=3)
    assert camera.width * camera.height >= _compiled.MIN_PIXELS
    for name, c in (("gt", camera), ("pred", camera.replace(pitch=0.01))):
        (tmp_path / name).mkdir()
        pf.save_field(tmp_path / name / "a.npz", pf.perspective_field(c, dtype=np.float32))
    code = textwrap.dedent(
        f"""
        import sys
        from pfields.cli import main
        status = main(["evaluate", {str(tmp_path / "pred")!r}, {str(tmp_path / "gt")!r},
                       "--json", "--quiet"])
        assert status == 0, status
        assert "numba" not in sys.modules, "numba imported for a job of one pair"
        """
    )
    env = {k: v for k, v in os.environ.items() if k != _compiled.ENV}
    env["PYTHONPATH"] = str(Path(pf.__file__).parents[1])
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
