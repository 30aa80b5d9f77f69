"""Evaluation throughput: pairs/s of ``pfields.evaluation.evaluate_paths`` at 1024×768.

    python benchmarks/evaluate.py [--pairs 32] [--repeat 3]

Rows, in one run on the same files: the 0.1 load (every field through the
``PerspectiveField`` constructor, one process — what ``pfields evaluate`` did before),
the load that checks a conforming file in a few passes, and that with 2 local
processes. Also the parts of one pair (load, ``field_errors``).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine, median_ms, table

import pfields as pf
from pfields.evaluation import evaluate_paths
from pfields.io import fields as io_fields


def make_pairs(root: Path, count: int, dtype: type) -> tuple[Path, Path]:
    gt, pred = root / "gt", root / "pred"
    gt.mkdir()
    pred.mkdir()
    rng = np.random.default_rng(0)
    for k in range(count):
        g = pf.Pinhole.from_degrees(1024, 768, vfov_deg=60, roll_deg=rng.uniform(-20, 20),
                                    pitch_deg=rng.uniform(-30, 30))  # fmt: skip
        p = g.replace(roll=g.roll + 0.02, pitch=g.pitch - 0.03)
        pf.save_field(gt / f"{k:04d}.npz", pf.perspective_field(g, dtype=dtype), camera=g)
        pf.save_field(pred / f"{k:04d}.npz", pf.perspective_field(p, dtype=dtype))
    return pred, gt


def seconds(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(root: Path, count: int, repeat: int, dtype: type) -> None:
    pred, gt = make_pairs(root, count, dtype)
    real = io_fields._conforming_field

    def old() -> None:
        io_fields._conforming_field = lambda arrays: None  # the constructor, always
        try:
            evaluate_paths(pred, gt)
        finally:
            io_fields._conforming_field = real

    base = seconds(old, repeat)
    one = seconds(lambda: evaluate_paths(pred, gt), repeat)
    two = seconds(lambda: evaluate_paths(pred, gt, workers=2), repeat)
    rows = [
        ["0.1: full constructor on load, 1 process", base, "1.00×"],
        ["conforming load, 1 process", one, f"{base / one:.2f}×"],
        ["conforming load, 2 processes (incl. start-up)", two, f"{base / two:.2f}×"],
    ]
    print(f"\n{count} pairs of 1024×768 {np.dtype(dtype).name} fields, median of {repeat}\n")
    print(
        table(
            ["evaluate", "ms/pair", "pairs/s", "vs 0.1"],
            [[r[0], f"{r[1] / count * 1e3:.1f}", f"{count / r[1]:.1f}", r[2]] for r in rows],
        )
    )
    f = pred / "0000.npz"
    a, b = pf.load_field(f), pf.load_field(gt / "0000.npz")
    arrays, _ = io_fields._read(f)
    up, lat, valid = arrays["up"], arrays["latitude"], arrays["valid"]
    parts = [
        ["np.load of the three arrays", median_ms(lambda: io_fields._read(f))],
        ["PerspectiveField constructor", median_ms(lambda: pf.PerspectiveField(up, lat, valid))],
        ["conforming check", median_ms(lambda: real(arrays))],
        ["field_errors", median_ms(lambda: pf.field_errors(a, b))],
    ]
    print()
    print(table(["one field's / pair's parts", "ms"], [[n, f"{v:.1f}"] for n, v in parts]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", type=int, default=32)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(machine(), "|", load)
    for dtype in (np.float32, np.float64):
        with tempfile.TemporaryDirectory() as tmp:
            measure(Path(tmp), args.pairs, args.repeat, dtype)


if __name__ == "__main__":
    main()
