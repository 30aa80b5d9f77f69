"""A batch of distortion cameras on torch against the NumPy loop over the same cameras.

Run: ``python benchmarks/batches_distortion.py [threads]`` (needs torch). Prints a Markdown
table of medians: ``perspective_field`` of 16 OPENCV cameras (Brown–Conrady with
``k1, k2, p1, p2``) at 320×240, as a loop over the plain cameras (the NumPy fast path,
float64 and float32) and as one torch batch (``pfields.stack``, float32 and float64; the
generic route, ``docs/backends.md``), with the field's agreement. (Zeroing the sampled
cameras' other coefficients can bring the fold into the image: the float32 batch's largest
error, 2.7e-2 rad, is at one camera's fold, where the map is singular; elsewhere ≤ 3e-5.)

On 2026-12-25 (the shared 2-core VM, load average 4.4, torch on one thread): NumPy loop
float64 613 ms, float32 519 ms; torch batch float32 549 ms, float64 1884 ms. With two
torch threads on that loaded machine the batch took 5.9 s (the threads contend).

Again at 06:17 UTC (load average 8.8, wall / CPU ms): one torch thread — NumPy loop float32
5655 / 565, torch batch float32 3958 / 843; two threads (the default) — NumPy loop 2709 /
656, torch batch 17325 / 4939. On a 2-core machine with four times as many runnable
processes as cores, torch's two intra-op threads wait for each other at every operation
(CPU ×6 over one thread); the float32 batch's largest error is now 1.0e-3 rad (at one
camera's fold; 2.7e-2 before the undistortion's final Newton step).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, table

import pfields as pf

N, WIDTH, HEIGHT = 16, 320, 240


def opencv_cameras(n: int = N, seed: int = 0) -> list[pf.Camera]:
    """``n`` OPENCV cameras (k1, k2, p1, p2; the other coefficients 0)."""
    rng = np.random.default_rng(seed)
    cams = pf.sample_cameras(n, rng, model="brown_conrady", width=WIDTH, height=HEIGHT)
    zero = dict.fromkeys(("k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"), 0.0)
    return [
        cam.replace(**zero, p1=float(rng.uniform(-2e-3, 2e-3)), p2=float(rng.uniform(-2e-3, 2e-3)))
        for cam in cams
    ]


def timed(fn: Callable[[], object], repeat: int = 5) -> tuple[float, float]:
    """Median wall-clock and CPU (this process, all threads) milliseconds of ``fn()``."""
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w)
        cpu.append(time.process_time() - c)
    return statistics.median(wall) * 1e3, statistics.median(cpu) * 1e3


def main() -> None:
    if len(sys.argv) > 1:
        torch.set_num_threads(int(sys.argv[1]))
    cams = opencv_cameras()
    rows = []
    want = [pf.perspective_field(c) for c in cams]
    for name, dtype in (("float32", np.float32), ("float64", np.float64)):
        wall, cpu = timed(lambda dt=dtype: [pf.perspective_field(c, dtype=dt) for c in cams])
        rows.append([f"NumPy loop, {name}", f"{wall:.0f}", f"{cpu:.0f}", "—"])
    for name, dtype in (("float32", torch.float32), ("float64", torch.float64)):
        batch = pf.stack(cams, like=torch.empty(0, dtype=dtype))
        wall, cpu = timed(lambda b=batch: pf.perspective_field(b))
        field = pf.perspective_field(batch)
        worst = 0.0
        for i, w in enumerate(want):
            up = field.up[i].double().numpy()
            lat = field.latitude[i].double().numpy()
            ok = field.valid[i].numpy() & w.valid
            cross = up[..., 0] * w.up[..., 1] - up[..., 1] * w.up[..., 0]
            angle = np.abs(np.arctan2(cross, (up * w.up).sum(-1)))[ok]
            worst = max(worst, float(angle.max()), float(np.abs(lat - w.latitude)[ok].max()))
        rows.append([f"torch batch, {name}", f"{wall:.0f}", f"{cpu:.0f}", f"{worst:.1e}"])
    print(machine(), f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"load average {os.getloadavg()[0]:.2f}; {N} cameras at {WIDTH}×{HEIGHT}\n")
    header = ["route", "wall ms", "CPU ms", "max error vs float64 NumPy (rad)"]
    print(table(header, rows))
    print("\n(medians of 5; CPU: this process, every thread)")


if __name__ == "__main__":
    main()
