"""Benchmark: ``calibrate_batch`` of 16 fields against a loop of ``calibrate``.

For each model: 16 cameras at 160×120 (``pf.sample_cameras``, the parameters calibration
holds by default at their defaults, so that the fit can be exact), their clean fields, fitted

- by a loop of the NumPy ``pf.calibrate(field, model)`` (its own starts);
- by ``pf.calibrate_batch`` on NumPy and on torch (float64, CPU), both from the default
  starts (each item's NumPy ``calibrate`` on 1024 pixels, then the batched solve on 4096)
  and from ``initial`` (the true cameras moved by 0.05 rad in roll and pitch and 5 % in
  focal: the batched Levenberg–Marquardt alone);
- on torch, the same with a backward pass from the focal lengths to the fields.

Each row also gives the largest roll/pitch error of the batch (degrees). Run:
``python benchmarks/calibrate_batch.py [--threads 1] [--repeat 3] [model ...]`` (needs torch;
default: pinhole and brown_conrady). Prints the machine, ``uptime`` and a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, table

import pfields as pf

BATCH, WIDTH, HEIGHT = 16, 160, 120


def _error_deg(cameras: list[pf.Camera], fitted: list[pf.Camera]) -> float:
    worst = 0.0
    for want, got in zip(cameras, fitted, strict=True):
        for name in ("roll", "pitch"):
            worst = max(worst, abs(float(getattr(got, name)) - getattr(want, name)))
    return math.degrees(worst)


def _rows(model: str, repeat: int) -> list[list[str]]:
    drawn = pf.sample_cameras(BATCH, 1, model=model, width=WIDTH, height=HEIGHT)
    held = {p.name: p.default for p in pf.MODELS[model].parameters if not p.estimated}
    cameras = [dataclasses.replace(c, **held) for c in drawn]  # lenses the fit can represent
    fields = [pf.perspective_field(c) for c in cameras]
    stacked = [np.stack([getattr(f, k) for f in fields]) for k in ("up", "latitude", "valid")]
    host = pf.PerspectiveField(*stacked)
    tensors = pf.PerspectiveField(*(torch.tensor(a) for a in stacked))
    moved = [
        dataclasses.replace(
            c, roll=c.roll + 0.05, pitch=c.pitch - 0.05, fx=c.fx * 1.05, fy=c.fy * 1.05
        )
        for c in cameras
    ]
    start_np = pf.stack(moved)
    start_t = pf.stack(moved, like=torch.empty(0, dtype=torch.float64))
    rows = []
    loop: list[pf.Camera] = []

    def numpy_loop() -> None:
        loop[:] = [pf.calibrate(f, model).camera for f in fields]

    base = median_ms(numpy_loop, repeat=repeat)
    rows.append(
        ["loop of `calibrate` (NumPy)", f"{base:.0f}", "1.00", f"{_error_deg(cameras, loop):.1e}"]
    )
    cases = {
        "`calibrate_batch`, NumPy, default starts": lambda: pf.calibrate_batch(host, model),
        "`calibrate_batch`, NumPy, from `initial`": lambda: pf.calibrate_batch(
            host, model, initial=start_np
        ),
        "`calibrate_batch`, torch, default starts": lambda: pf.calibrate_batch(tensors, model),
        "`calibrate_batch`, torch, from `initial`": lambda: pf.calibrate_batch(
            tensors, model, initial=start_t
        ),
    }
    for name, fn in cases.items():
        out: list[object] = []
        ms = median_ms(lambda fn=fn, out=out: out.append(fn()), repeat=repeat)
        fit = out[-1]
        assert isinstance(fit, pf.BatchCalibration)
        err = _error_deg(cameras, list(fit.camera))
        rows.append([name, f"{ms:.0f}", f"{ms / base:.2f}", f"{err:.1e}"])

    def with_backward() -> None:
        up = tensors.up.clone().requires_grad_(True)
        graph = pf.PerspectiveField(up, tensors.latitude, tensors.valid)
        fit = pf.calibrate_batch(graph, model, initial=start_t)
        fit.camera.fx.sum().backward()

    ms = median_ms(with_backward, repeat=repeat)
    rows.append(["… torch from `initial`, with backward", f"{ms:.0f}", f"{ms / base:.2f}", "—"])
    return [[model, *r] for r in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", default=["pinhole", "brown_conrady"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(machine())
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    print(f"torch threads: {torch.get_num_threads()}; {BATCH} fields of {WIDTH}×{HEIGHT}\n")
    rows = [row for model in args.models for row in _rows(model, args.repeat)]
    print(table(["model", "route", "ms", "× loop", "max roll/pitch error °"], rows))
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
