"""Evaluation throughput: pairs/s of ``pfields evaluate`` at 1024×768.

    python benchmarks/evaluate.py [--pairs 48] [--repeat 3] [--baseline 0.1.0-checkout/src]

Rows, in one run on the same files, each the whole command (``pfields evaluate PRED GT
--json``) from start to exit with its CPU time over all its processes: with
``--baseline``, pfields 0.1.0's own command (``PYTHONPATH`` set to that source tree; the
ratios are then against it); today's code with every field through the
``PerspectiveField`` constructor (the 0.1 way to load); the load that checks a conforming
file in a few passes, and that with ``--workers 2``. Also the parts of one pair (load,
checks, ``field_errors``).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine, median_ms, table

import pfields as pf
from pfields.io import fields as io_fields


def read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The three members of a field file, read as ``load_field`` reads them."""
    with io_fields._Archive(path) as archive:
        return {k: archive.read(k, *archive.header(k)) for k in ("latitude", "up", "valid")}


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


#: ``pfields evaluate`` (with the 0.1 load on request), then the fork server stopped and
#: waited for, so that the CPU time of its workers counts in this process's children's.
COMMAND = """
import multiprocessing.forkserver, sys
import pfields.io.fields as files
from pfields.cli import main
if sys.argv[1] == "0.1":
    files._conforming_field = lambda arrays: None  # the constructor, always
status = main(["evaluate", *sys.argv[2:], "--json", "--quiet"])
getattr(multiprocessing.forkserver._forkserver, "_stop", lambda: None)()
sys.exit(status)
"""


#: ``pfields evaluate`` of another source tree (``--baseline``: a checkout of 0.1.0).
BASELINE = """
import sys
from pfields.cli import main
sys.exit(main(["evaluate", *sys.argv[1:], "--json"]))
"""


def command(repeat: int, *args: str, baseline: Path | None = None) -> tuple[float, float]:
    """Median wall-clock and CPU seconds (all processes) of the command."""
    times, cpus = [], []
    code = COMMAND if baseline is None else BASELINE
    env = None if baseline is None else {**os.environ, "PYTHONPATH": str(baseline)}
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code, *args], check=True, capture_output=True,
                       env=env)  # fmt: skip
        times.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return statistics.median(times), statistics.median(cpus)


def measure(root: Path, count: int, repeat: int, dtype: type, baseline: Path | None) -> None:
    pred, gt = make_pairs(root, count, dtype)
    p, g = str(pred), str(gt)
    base, base_cpu = command(repeat, "0.1", p, g)
    released = command(repeat, p, g, baseline=baseline) if baseline is not None else None
    one, one_cpu = command(repeat, "new", p, g)
    two, two_cpu = command(repeat, "new", p, g, "--workers", "2")
    rows = [
        ["today's code, every field through the constructor", base, base_cpu],
        ["conforming load, 1 process", one, one_cpu],
        ["conforming load, --workers 2", two, two_cpu],
    ]
    if released is not None:
        rows.insert(0, ["pfields 0.1.0 as released (--baseline), 1 process", *released])
        base, base_cpu = released
    print(f"\n{count} pairs of 1024×768 {np.dtype(dtype).name} fields, median of {repeat}\n")
    print(
        table(
            ["pfields evaluate", "wall s", "ms/pair", "pairs/s", "CPU s", "CPU ms/pair",
             "vs row 1 (wall)", "vs row 1 (CPU)"],
            [
                [r[0], f"{r[1]:.2f}", f"{r[1] / count * 1e3:.1f}", f"{count / r[1]:.1f}",
                 f"{r[2]:.2f}", f"{r[2] / count * 1e3:.1f}", f"{base / r[1]:.2f}×",
                 f"{base_cpu / r[2]:.2f}×"]
                for r in rows
            ],
        )
    )  # fmt: skip
    real = io_fields._conforming_field
    f = pred / "0000.npz"
    a, b = pf.load_field(f), pf.load_field(gt / "0000.npz")
    arrays = read_arrays(f)
    up, lat, valid = arrays["up"], arrays["latitude"], arrays["valid"]
    parts = [
        ["reading the three arrays (CRC checked)", median_ms(lambda: read_arrays(f))],
        ["PerspectiveField constructor", median_ms(lambda: pf.PerspectiveField(up, lat, valid))],
        ["conforming check", median_ms(lambda: real(arrays))],
        ["field_errors", median_ms(lambda: pf.field_errors(a, b))],
    ]
    print()
    print(table(["one field's / pair's parts", "ms"], [[n, f"{v:.1f}"] for n, v in parts]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", type=int, default=48)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--baseline", type=Path, default=None,
        help="the src/ folder of a 0.1.0 checkout: its own pfields evaluate as a row",
    )  # fmt: skip
    args = parser.parse_args()
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(machine(), "|", load)
    for dtype in (np.float32, np.float64):
        with tempfile.TemporaryDirectory() as tmp:
            measure(Path(tmp), args.pairs, args.repeat, dtype, args.baseline)


if __name__ == "__main__":
    main()
