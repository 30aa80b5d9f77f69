"""Evaluation throughput: pairs/s of ``pfields evaluate`` at 1024×768.

    python benchmarks/evaluate.py [--pairs 48] [--repeat 3] [--baseline 0.1.0-checkout/src]
                                  [--parts-only] [--dtype float64]

Rows, in one run on the same files, each the whole command (``pfields evaluate PRED GT
--json``) from start to exit with its CPU time over all its processes: with
``--baseline``, pfields 0.1.0's own command (``PYTHONPATH`` set to that source tree; the
ratios are then against it); today's code with every field through the
``PerspectiveField`` constructor (the 0.1 way to load); today's command one pair at a
time (``--threads 1``) without and with ``pfields[fast]`` (``PFIELDS_COMPILED=0
PFIELDS_CRC=zlib``: the NumPy route and zlib's CRC, as without the extra; with it, ISA-L's
CRC and the compiled kernel where the job repays its load, ``evaluation.KERNEL_MIN_PIXELS``:
not at 48 pairs of 1024×768) and with the kernel forced, the default two threads the same
three ways, and ``--workers 2``. Also the parts of one pair (load,
checks, ``field_errors``), each the median of its CPU time taken in turns (less sensitive
to other processes than wall-clock time), with the floor of the reading: the CRC-32 over
the file's bytes (zlib's and ISA-L's), which every read of a stored member pays.
``--parts-only`` skips the commands. The tables print as Markdown rows, ready to paste.

Every command runs with its bytecode cached, as an installed package's is (``_common.
cache_bytecode``; before session 33 each compiled pfields' ~100 modules first where
``PYTHONDONTWRITEBYTECODE`` is set): 0.1.0's tree too; the first output line says so
(``--no-bytecode-cache``: as before).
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
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
from _common import bytecode_line, cache_bytecode, machine, table

import pfields as pf
from pfields import _crc
from pfields.io import _archive
from pfields.metrics import per_pixel, summaries

try:
    from isal.isal_zlib import crc32 as isal_crc32
except ImportError:  # without pfields[fast]
    isal_crc32 = None


def read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The three members of a field file, read as ``load_field`` reads them."""
    with _archive.Archive(path) as archive:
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
import pfields.io._archive as archive
from pfields.cli import main
if sys.argv[1] == "0.1":
    archive.conforming_field = lambda *arguments: None  # the constructor, always
if sys.argv[1] == "kernel":  # the compiled kernel whatever the job's size
    import pfields.evaluation
    pfields.evaluation.KERNEL_MIN_PIXELS = 0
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


#: The environment of a command without ``pfields[fast]``'s effects: NumPy and zlib.
PLAIN = {"PFIELDS_COMPILED": "0", "PFIELDS_CRC": "zlib"}
#: ... and with them (the kernels and ISA-L's CRC when installed).
FAST = {"PFIELDS_COMPILED": "1", "PFIELDS_CRC": "isal"}


def command(
    repeat: int, *args: str, baseline: Path | None = None, env: dict[str, str] | None = None
) -> tuple[float, float]:
    """Median wall-clock and CPU seconds (all processes) of the command.

    After one untimed run: the bytecode cache (``cache_bytecode``) and the page cache are
    filled, for every tree alike.
    """
    times, cpus = [], []
    code = COMMAND if baseline is None else BASELINE
    extra = {"PYTHONPATH": str(baseline)} if baseline is not None else {}
    env = {**os.environ, **FAST, **(env or {}), **extra}
    subprocess.run([sys.executable, "-c", code, *args], check=True, capture_output=True, env=env)
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code, *args], check=True, capture_output=True,
                       env=env)  # fmt: skip
        times.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return statistics.median(times), statistics.median(cpus)


def cpu_ms(parts: dict[str, Callable[[], object]], repeat: int) -> dict[str, float]:
    """Median CPU milliseconds of each part, the parts taken in turns ``repeat`` times."""
    times: dict[str, list[float]] = {name: [] for name in parts}
    for fn in parts.values():
        fn()  # warm-up
    for _ in range(repeat):
        for name, fn in parts.items():
            start = time.process_time()
            fn()
            times[name].append(time.process_time() - start)
    return {name: statistics.median(v) * 1e3 for name, v in times.items()}


def crc_of_file(path: Path, crc: Callable[[bytes], int] = zlib.crc32) -> int:
    """The CRC-32 over the file's bytes (``crc``: zlib's, ISA-L's): the floor of reading it."""
    with path.open("rb") as handle:
        return crc(handle.read())


def libm_up_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The up angle as 0.1.0 computed it (NumPy's ``arctan2``, libm's scalar call here)."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    return np.arctan2(np.abs(cross), dot)


def parts_of_a_pair(pred: Path, gt: Path, repeat: int) -> None:
    real = _archive.conforming_field
    f, g = pred / "0000.npz", gt / "0000.npz"
    a, b = pf.load_field(f), pf.load_field(g)
    arrays = read_arrays(f)
    up, lat, valid = arrays["up"], arrays["latitude"], arrays["valid"]
    float32 = a.dtype == np.float32
    angle = per_pixel._up_angle_of_float32 if float32 else per_pixel._up_angle
    wide = (a.up.astype(np.float64), b.up.astype(np.float64))
    grid = (a.up, b.up, a.latitude, b.latitude)
    numpy_route = plain(lambda: per_pixel._grid_errors(*grid))
    errors = [e.reshape(-1) for e in per_pixel._grid_errors(*grid)]
    parts = {
        "one field: zlib.crc32 of the file's bytes (the floor of reading)": lambda: crc_of_file(f),
    }
    if isal_crc32 is not None:
        parts["one field: ISA-L's crc32 of the file's bytes (pfields[fast])"] = lambda: crc_of_file(
            f, isal_crc32
        )
    parts.update({
        "one field: reading the three arrays, zlib's CRC": plain(lambda: read_arrays(f)),
        "one field: reading the three arrays, pfields[fast]": lambda: read_arrays(f),
        "one field: conforming check": lambda: real(arrays),
        "one field: PerspectiveField constructor (the 0.1 load's checks)": lambda: (
            pf.PerspectiveField(up, lat, valid)
        ),
        "one field: load_field, pfields[fast]": lambda: pf.load_field(f),
        "pair: up angle, NumPy route": lambda: angle(a.up, b.up),
        "pair: up angle with np.arctan2 in float64 (0.1.0's)": lambda: libm_up_angle(*wide),
        "pair: both per-pixel errors, NumPy route": numpy_route,
        "pair: both per-pixel errors, compiled kernel (pfields[fast])": lambda: (
            per_pixel._grid_errors(*grid)
        ),
        "pair: the two exact medians (a sample's bracket, session 33)": lambda: [
            summaries._median(e, 1.0) for e in errors
        ],
        "pair: the two exact medians, one np.partition each (before)": lambda: [
            partition_median(e) for e in errors
        ],
        "pair: field_errors, NumPy route": plain(lambda: pf.field_errors(a, b)),
        "pair: field_errors, pfields[fast]": lambda: pf.field_errors(a, b),
    })  # fmt: skip
    size = f.stat().st_size / 2**20
    ms = cpu_ms(parts, max(5, 3 * repeat))
    print(f"\nParts ({a.dtype.name}, one file {size:.1f} MiB), CPU ms, median in turns\n")
    print(table(["part", "CPU ms"], [[n, f"{v:.2f}"] for n, v in ms.items()]))


def partition_median(errors: np.ndarray) -> float:
    """The median as before session 33: one ``np.partition`` at ``n // 2`` and a max."""
    k = errors.size // 2
    part = np.partition(errors, k)
    return float(part[k] if errors.size % 2 else (part[:k].max() + part[k]) / 2)


def plain(fn: Callable[[], object]) -> Callable[[], object]:
    """``fn`` with ``PFIELDS_COMPILED=0`` and zlib's CRC (as without ``pfields[fast]``)."""

    def run() -> object:
        saved = {k: os.environ.get(k) for k in PLAIN}
        os.environ.update(PLAIN)
        _crc.implementation.cache_clear()
        try:
            return fn()
        finally:
            for k, v in saved.items():
                if v is None:
                    del os.environ[k]
                else:
                    os.environ[k] = v
            _crc.implementation.cache_clear()

    return run


def measure(
    root: Path, count: int, repeat: int, dtype: type, baseline: Path | None, commands: bool
) -> None:
    pred, gt = make_pairs(root, count, dtype)
    if commands:
        run_commands(pred, gt, count, repeat, dtype, baseline)
    parts_of_a_pair(pred, gt, repeat)


def run_commands(
    pred: Path, gt: Path, count: int, repeat: int, dtype: type, baseline: Path | None
) -> None:
    p, g = str(pred), str(gt)
    specs = [
        ("today's code, every field through the constructor, 1 thread", ("0.1", "--threads", "1"),
         PLAIN),
        ("1 process, 1 thread, without pfields[fast]", ("new", "--threads", "1"), PLAIN),
        ("1 process, 1 thread, pfields[fast] (kernel as the job decides)",
         ("new", "--threads", "1"), FAST),
        ("1 process, 1 thread, pfields[fast], kernel forced", ("kernel", "--threads", "1"), FAST),
        ("1 process, 2 threads (default), without pfields[fast]", ("new",), PLAIN),
        ("1 process, 2 threads (default), pfields[fast] (kernel as the job decides)", ("new",),
         FAST),
        ("1 process, 2 threads, pfields[fast], kernel forced", ("kernel",), FAST),
        ("--workers 2, pfields[fast]", ("new", "--workers", "2"), FAST),
    ]  # fmt: skip
    rows = []
    if baseline is not None:
        rows.append(["pfields 0.1.0 as released (--baseline)",
                     *command(repeat, p, g, baseline=baseline)])  # fmt: skip
    for name, (kind, *options), env in specs:
        rows.append([name, *command(repeat, kind, p, g, *options, env=env)])
    base, base_cpu = rows[0][1], rows[0][2]
    print(f"\n{count} pairs of 1024×768 {np.dtype(dtype).name} fields, median of {repeat}, "
          "the whole command (start-up included)\n")  # fmt: skip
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pairs", type=int, default=48)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--baseline", type=Path, default=None,
        help="the src/ folder of a 0.1.0 checkout: its own pfields evaluate as a row",
    )  # fmt: skip
    parser.add_argument("--parts-only", action="store_true", help="only the parts of a pair")
    parser.add_argument("--dtype", choices=("float32", "float64"), action="append",
                        help="the fields' dtype (repeatable; default both)")  # fmt: skip
    parser.add_argument("--no-bytecode-cache", action="store_true",
                        help="compile pfields on every start, as runs before session 33 "
                             "did where PYTHONDONTWRITEBYTECODE is set")  # fmt: skip
    args = parser.parse_args()
    if not args.no_bytecode_cache:
        cache_bytecode()
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(bytecode_line())
    print(machine(), "|", load)
    for name in args.dtype or ("float32", "float64"):
        with tempfile.TemporaryDirectory() as tmp:
            count = 1 if args.parts_only else args.pairs
            measure(Path(tmp), count, args.repeat, np.dtype(name).type, args.baseline,
                    not args.parts_only)  # fmt: skip
    print("\n" + subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
