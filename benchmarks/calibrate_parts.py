"""Where a noisy every-pixel ``calibrate`` spends its time (``benchmarks/calibrate_parts.py``).

The case of ``benchmarks/fields.py --carried`` (a 320² pinhole field, vfov 70°, roll 10°,
pitch −20°, principal point off-centre, ``perturb_field(..., sigma_px=8)``, every pixel):
``--repeat`` calls in one process, each part's wall-clock and CPU time (the parts are wrapped where
``calibrate`` calls them; nothing else changes), medians over the calls. The parts:
validation and sampling (``prepare``), the constant-field check (``is_constant``), the start
on the default grid (``best_starts``: the closed-form candidates and their solve on 4096
pixels), the solve on every pixel, its covariance (``ImageFit.uncertainty``), the model
check and the rest of the diagnostics, and what is left of the call (the result).
``--baseline SRC``: the same table for another checkout's ``src`` (e.g. main's),
its calls taking turns with this one's (two processes, one call each per round), and the
medians of the ratios per round. ``--numpy``: also this checkout with ``PFIELDS_COMPILED=0``
(the NumPy routes, when numba is installed), in the same rounds.

Run with ``OPENBLAS_NUM_THREADS=1`` for the single-threaded work; without it, OpenBLAS's
threads spin on a loaded 2-core machine and count as CPU time.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

PARTS = (
    ("prepare", "validation and sampling (prepare)"),
    ("is_constant", "the constant-field check (is_constant)"),
    ("best_starts", "start on the default grid (best_starts)"),
    ("solve_image", "solve on every pixel, with its covariance (solve_image)"),
    ("uncertainty", "  of it: the covariance (ImageFit.uncertainty)"),
    ("diagnose", "diagnostics (diagnose)"),
    ("model_check", "  of it: the model check"),
)
#: The parts that do not overlap: the call's rest is its time less theirs.
TOP = ("prepare", "is_constant", "best_starts", "solve_image", "diagnose")


def worker() -> None:
    """Answer each line of stdin with the JSON timings of one call (after one warm-up)."""
    import pfields as pf
    from pfields.calibration import calibrate, diagnostics, fit, perturb_field, solve

    acc: dict[str, list[float]] = {}

    def wrap(owner: Any, name: str) -> None:
        function = getattr(owner, name)

        @functools.wraps(function)
        def timed(*args: Any, **kwargs: Any) -> Any:
            start, start_cpu = time.perf_counter(), time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                total = acc.setdefault(name, [0.0, 0.0])
                total[0] += 1e3 * (time.perf_counter() - start)
                total[1] += 1e3 * (time.process_time() - start_cpu)

        setattr(owner, name, timed)

    for owner, name in (
        (solve, "prepare"),
        (solve, "is_constant"),
        (solve, "best_starts"),
        (solve, "solve_image"),
        (fit.ImageFit, "uncertainty"),
        (solve, "diagnose"),
        (diagnostics, "model_check"),
    ):
        wrap(owner, name)
    size = 320
    cam = pf.Pinhole.from_degrees(
        size, size, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=0.45 * size, cy=0.55 * size
    )
    noisy = perturb_field(pf.perspective_field(cam), 0, sigma_px=size / 40)
    calibrate(noisy, max_pixels=None)
    print("ready", flush=True)
    for _ in sys.stdin:
        acc.clear()
        start, start_cpu = time.perf_counter(), time.process_time()
        result = calibrate(noisy, max_pixels=None)
        wall = 1e3 * (time.perf_counter() - start)
        cpu = 1e3 * (time.process_time() - start_cpu)
        camera = [result.camera.roll, result.camera.pitch, result.camera.fx, result.camera.cx]
        answer = {"wall": wall, "cpu": cpu, "parts": acc, "nfev": result.nfev, "camera": camera}
        print(json.dumps(answer), flush=True)


def _start(src: str, compiled: bool = True) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=src)
    if not compiled:
        env["PFIELDS_COMPILED"] = "0"
    process = subprocess.Popen(
        [sys.executable, __file__, "--worker"],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert process.stdout is not None
    if process.stdout.readline().strip() != "ready":
        raise RuntimeError(f"the worker for {src} did not start")
    return process


def _call(process: subprocess.Popen[str]) -> dict[str, Any]:
    assert process.stdin is not None
    assert process.stdout is not None
    process.stdin.write("go\n")
    process.stdin.flush()
    data: dict[str, Any] = json.loads(process.stdout.readline())
    return data


def main() -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from _common import machine, table

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=9, help="calls (rounds with --baseline)")
    parser.add_argument("--baseline", default="", help="another checkout's src to compare")
    parser.add_argument("--numpy", action="store_true", help="also this src's NumPy routes")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker()
        return
    here = str(Path(__file__).resolve().parent.parent / "src")
    sources = {"this": here} | ({"numpy": here} if args.numpy else {})
    sources |= {"baseline": args.baseline} if args.baseline else {}
    processes = {key: _start(src, key != "numpy") for key, src in sources.items()}
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in sources}
    for _ in range(args.repeat):  # the checkouts take turns, one call each per round
        for key, process in processes.items():
            runs[key].append(_call(process))
    for process in processes.values():
        assert process.stdin is not None
        process.stdin.close()
        process.wait()
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Machine: {machine()}")
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(f"OPENBLAS_NUM_THREADS={threads}; uptime: {load}\n")
    header = ["part (ms a call)"]
    rows = []
    for key in sources:
        header += [f"{key} wall", f"{key} CPU"]
    for name, label in PARTS:
        row = [label]
        for key in sources:
            parts = [r["parts"].get(name, [0.0, 0.0]) for r in runs[key]]
            row += [f"{statistics.median(p[0] for p in parts):.1f}"]
            row += [f"{statistics.median(p[1] for p in parts):.1f}"]
        rows.append(row)
    row = ["the rest (the result, held widening, warnings)"]
    for key in sources:
        for k, what in enumerate(("wall", "cpu")):
            rest = [r[what] - sum(r["parts"].get(n, [0.0, 0.0])[k] for n in TOP) for r in runs[key]]
            row += [f"{statistics.median(rest):.1f}"]
    rows.append(row)
    row = ["**the whole call** (median)"]
    for key in sources:
        walls = [r["wall"] for r in runs[key]]
        cpus = [r["cpu"] for r in runs[key]]
        row += [f"**{statistics.median(walls):.1f}**", f"**{statistics.median(cpus):.1f}**"]
    rows.append(row)
    print(table(header, rows))
    for key in sources:
        print(f"{key}: nfev {runs[key][0]['nfev']}, roll pitch fx cx {runs[key][0]['camera']}")
    for other in [k for k in ("numpy", "baseline") if k in runs]:
        for what in ("wall", "cpu"):
            ratio = statistics.median(
                a[what] / b[what] for a, b in zip(runs["this"], runs[other], strict=True)
            )
            print(f"this / {other}, {what}, median of {args.repeat} rounds: {ratio:.3f}")


if __name__ == "__main__":
    main()
