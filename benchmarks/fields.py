"""Benchmark perspective_field: ``python benchmarks/fields.py [--repeat N] [--sizes]``.

Default: the issue-15 rows at 1920×1080, measured as paired runs that take turns (the
floor, the pinhole closed form and every other model in both dtypes, one call each per
round), so that load from other processes hits all of them alike; the table gives
medians and the ratios to the floor and to the pinhole float32 closed form, per round.
The "floor" allocates and fills the three output arrays once: the memory-bandwidth bound.

The lens models (every distortion model of ``docs/cameras.md``) run in float32.

``--sizes``: the full table (640×480 and 1920×1080, both routes, peak extra memory; the lens
models' closed form in float32).
``--case NAME --repeat 1 [--size 320x240]``: run one case only (e.g. under
``valgrind --tool=callgrind``, whose instruction counts do not depend on the load).
``--lenses``: the lens models' table of ``docs/cameras.md``: CPU milliseconds (best of
``--repeat`` rounds taking turns) at 640×480 and 1920×1080 in float32 beside the pinhole.
``--instructions``: every 1080p float32 case at 320×240 under callgrind, the instructions per
field and their ratio to the pinhole's (slow: a few minutes).
``--carried``: the carried-over targets of issue 24 in one run (rounds taking turns, CPU
and wall-clock ratios per round): the pinhole float32 field against the floor, unified
float64 against float32, ``Homography.field`` against ``cv2.warpPerspective`` (the cases
of ``benchmarks/transforms.py``) and a noisy 320² ``calibrate`` on every pixel (the case of
``benchmarks/calibrate.py``'s speed study); ``evaluate`` is ``benchmarks/evaluate.py``'s.
The pinhole and warped-pinhole rows run both routes in the same rounds: the compiled kernel
(numba installed: ``pip install "pfields[fast]"``) and the NumPy route
(``PFIELDS_COMPILED=0``); without numba the two are the same route, and the table says so.
The compiled rows run on the default threads (``pfields._compiled.get_num_threads()``: bands of
rows), and the pinhole's also on one thread.
``--threads``: the compiled pinhole kernel on one thread against the same kernel in bands
of rows on 2 and 3 threads (``pfields._compiled.set_num_threads``), float32 and float64, CPU
and wall clock.
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import compiled_route, machine, median_ms, numpy_route, on_threads, peak_mib, table

import pfields as pf
from pfields import _compiled
from pfields.cameras._grid import KERNELS

WIDTH, HEIGHT = 1920, 1080
#: The cameras with a compiled kernel: their plain case names are the NumPy route
#: (``PFIELDS_COMPILED=0``), so that every ratio to the pinhole keeps its meaning; the
#: compiled route is the case ``"… , compiled"``.
PROJECTIVE = ("pinhole", "warped pinhole")
#: Orientation of every benchmarked lens.
POSE = {"roll": 0.2, "pitch": 0.4}


def cameras(w: int, h: int) -> dict[str, pf.Camera]:
    pin = pf.Pinhole.from_degrees(w, h, vfov_deg=60, roll_deg=10, pitch_deg=20, cx=0.45 * w)
    return {
        "pinhole": pin,
        "unified": pf.UnifiedSpherical.from_fov(w, h, 2.6, xi=0.9, roll=0.2, pitch=0.4),
        "equirectangular": pf.Equirectangular(
            w, h, w / (2 * np.pi), h / np.pi, w / 2, h / 2, roll=0.2, pitch=0.4
        ),
        "warped pinhole": pf.Warped(
            pin, np.array([[1.0, 0.05, 3.0], [0.02, 0.95, 2.0], [2e-5, 1e-5, 1.0]]), w, h
        ),
    }


def lenses(w: int, h: int) -> dict[str, pf.Camera]:
    wide = math.radians(150)
    return {
        "brown_conrady radial": pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.1, k2=0.01, **POSE),
        "brown_conrady 12 coefficients": pf.BrownConrady.from_fov(
            w,
            h,
            1.2,
            k1=-0.1,
            k2=0.01,
            p1=1e-3,
            p2=-1e-3,
            k3=1e-3,
            k4=0.01,
            s1=1e-3,
            s3=-1e-3,
            **POSE,
        ),
        "kannala_brandt": pf.KannalaBrandt.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, k3=1e-3, k4=-1e-4, **POSE
        ),
        "thin_prism_fisheye": pf.ThinPrismFisheye.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
        "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye.from_fov(
            w, h, wide, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
        "fov": pf.FieldOfView.from_fov(w, h, wide, omega=0.9, **POSE),
        "division": pf.Division.from_fov(w, h, wide, k1=-0.2, **POSE),
        "eucm": pf.EnhancedUnified.from_fov(w, h, wide, alpha=0.6, beta=1.1, **POSE),
        "double_sphere": pf.DoubleSphere.from_fov(w, h, wide, xi=-0.2, alpha=0.6, **POSE),
    }


def floor(w: int, h: int, dtype: type) -> None:
    up = np.empty((h, w, 2), dtype=dtype)
    lat = np.empty((h, w), dtype=dtype)
    valid = np.empty((h, w), dtype=bool)
    up.fill(1.0)
    lat.fill(1.0)
    valid.fill(True)


def cases(w: int, h: int) -> dict[str, Callable[[], object]]:
    out: dict[str, Callable[[], object]] = {
        "floor float32": lambda: floor(w, h, np.float32),
        "floor float64": lambda: floor(w, h, np.float64),
    }
    for name, cam in cameras(w, h).items():
        for dtype in (np.float32, np.float64):
            key = f"{name} {np.dtype(dtype).name}"
            out[key] = lambda cam=cam, dtype=dtype: pf.perspective_field(cam, dtype=dtype)
            if name in PROJECTIVE:  # the plain name is the NumPy route, as before numba
                out[f"{key}, compiled"] = out[key]
                out[key] = numpy_route(out[key])
    for name, cam in lenses(w, h).items():
        out[f"{name} float32"] = lambda cam=cam: pf.perspective_field(cam, dtype=np.float32)
    return out


def rounds(
    functions: dict[str, Callable[[], object]], repeat: int
) -> tuple[dict[str, list[float]], dict[str, list[float]], str]:
    """CPU and wall ms of each function over ``repeat`` rounds taking turns (after a warm-up
    call each), and the machine's ``uptime`` after them."""
    for function in functions.values():
        function()
    cpu: dict[str, list[float]] = {name: [] for name in functions}
    wall: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeat):
        for name, function in functions.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            function()
            cpu[name].append(1e3 * (time.process_time() - start_cpu))
            wall[name].append(1e3 * (time.perf_counter() - start))
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    return cpu, wall, load


def paired(repeat: int) -> None:
    functions = cases(WIDTH, HEIGHT)
    for function in functions.values():
        function()
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeat):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append(1e3 * (time.perf_counter() - start))
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    print(f"{WIDTH}×{HEIGHT}, {repeat} rounds taking turns; uptime: {load}\n")

    def ratio(name: str, reference: str) -> str:
        per_round = [a / b for a, b in zip(times[name], times[reference], strict=True)]
        return f"{statistics.median(per_round):.2f}"

    rows = []
    for name, ts in times.items():
        dtype = name.removesuffix(", compiled").rsplit(" ", 1)[1]
        rows.append(
            [
                name,
                f"{statistics.median(ts):.1f}",
                f"{min(ts):.1f}",
                ratio(name, f"floor {dtype}"),
                ratio(name, "pinhole float32"),
                ratio(name, double)
                if (double := name.replace("float32", "float64")) in times
                else "",
            ]
        )
    header = ["case", "median ms", "min ms", "× floor", "× pinhole f32", "f32 / f64"]
    print(table(header, rows))


def sizes() -> None:
    rows = []
    for w, h in [(640, 480), (1920, 1080)]:
        for dtype in (np.float32, np.float64):
            out_mib = (h * w * (3 * np.dtype(dtype).itemsize + 1)) / 2**20
            rows.append(
                [
                    f"{w}×{h}",
                    "output alloc + fill (floor)",
                    np.dtype(dtype).name,
                    f"{median_ms(lambda w=w, h=h, dtype=dtype: floor(w, h, dtype)):.1f}",
                    f"{out_mib:.1f}",
                    "",
                ]
            )
            every = {**cameras(w, h), **(lenses(w, h) if dtype is np.float32 else {})}
            for name, cam in every.items():
                for method in ("closed_form", "finite_difference"):
                    if dtype is np.float32 and method != "closed_form":
                        continue

                    def run(cam=cam, method=method, dtype=dtype):
                        return pf.perspective_field(cam, method=method, dtype=dtype)

                    ms = median_ms(run, repeat=5)
                    extra = peak_mib(run) - out_mib
                    rows.append(
                        [
                            f"{w}×{h}",
                            f"{name} {method}",
                            np.dtype(dtype).name,
                            f"{ms:.1f}",
                            f"{out_mib:.1f}",
                            f"{extra:.1f}",
                        ]
                    )
    print(f"Machine: {machine()}; {compiled_route()}\n")
    print(
        table(["size", "camera / path", "dtype", "median ms", "output MiB", "extra peak MiB"], rows)
    )


def lens_table(repeat: int) -> None:
    """CPU ms (best of ``repeat`` rounds taking turns) of every lens model in float32."""
    sizes = [(640, 480), (1920, 1080)]
    every = {
        size: {
            "pinhole": cameras(*size)["pinhole"],
            **lenses(*size),
            "unified": cameras(*size)["unified"],
            "pinhole, compiled": cameras(*size)["pinhole"],
        }
        for size in sizes
    }
    run = {  # the pinhole on its NumPy route: the reference of every ratio
        name: (lambda f: f) if name != "pinhole" else numpy_route for name in every[sizes[0]]
    }
    best: dict[tuple[tuple[int, int], str], float] = {}
    for size, cams in every.items():
        for name, cam in cams.items():
            run[name](partial(pf.perspective_field, cam, dtype=np.float32))()
            best[size, name] = math.inf
    for _ in range(repeat):
        for size, cams in every.items():
            for name, cam in cams.items():
                function = run[name](partial(pf.perspective_field, cam, dtype=np.float32))
                start = time.process_time()
                function()
                best[size, name] = min(best[size, name], time.process_time() - start)
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    print(f"CPU ms, best of {repeat} rounds taking turns, float32; uptime: {load}")
    print(f"(the compiled route takes grids from {_compiled.MIN_PIXELS} pixels on)\n")
    big = sizes[-1]
    rows = [
        [
            name,
            *(f"{1e3 * best[size, name]:.1f}" for size in sizes),
            f"{best[big, name] / best[big, 'pinhole']:.2f}",
        ]
        for name in every[big]
    ]
    print(table(["model", "640×480 ms", "1920×1080 ms", "× pinhole at 1080p"], rows))


def carried(repeat: int) -> None:
    """The carried-over targets of issue 24: rows to paste into docs/performance.md."""
    from pfields.calibration import calibrate, perturb_field
    from transforms import Case

    cams = cameras(WIDTH, HEIGHT)
    warp = Case()
    size = 320
    pin = pf.Pinhole.from_degrees(
        size, size, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=0.45 * size, cy=0.55 * size
    )
    noisy = perturb_field(pf.perspective_field(pin), 0, sigma_px=size / 40)

    def field(name: str) -> Callable[[], object]:
        return lambda: pf.perspective_field(cams[name], dtype=np.float32)

    functions: dict[str, Callable[[], object]] = {
        "floor float32": lambda: floor(WIDTH, HEIGHT, np.float32),
        "pinhole float32, compiled": field("pinhole"),
        "pinhole float32, compiled, one thread": on_threads(1, field("pinhole")),
        "pinhole float32": numpy_route(field("pinhole")),
        "warped pinhole float32, compiled": field("warped pinhole"),
        "warped pinhole float32": numpy_route(field("warped pinhole")),
        "unified float32": lambda: pf.perspective_field(cams["unified"], dtype=np.float32),
        "unified float64": lambda: pf.perspective_field(cams["unified"], dtype=np.float64),
        "cv2.warpPerspective float32 ×3": warp.floor,
        "Homography.field float32": lambda: warp.homography.field(warp.field32),
        "calibrate, noisy 320², every pixel": lambda: calibrate(noisy, max_pixels=None),
    }
    cpu, wall, load = rounds(functions, repeat)
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    print(f"{repeat} rounds taking turns; uptime: {load}\n")

    def ratio(times: dict[str, list[float]], name: str, reference: str) -> float:
        return statistics.median(a / b for a, b in zip(times[name], times[reference], strict=True))

    print(table(
        ["case", "CPU ms (median)", "wall ms (median)"],
        [[n, f"{statistics.median(cpu[n]):.1f}", f"{statistics.median(wall[n]):.1f}"]
         for n in functions],
    ))  # fmt: skip
    print()
    targets = [
        ("pinhole float32 field, 1920×1080, × the allocate-and-fill floor: compiled", "≤ 2.5×",
         "pinhole float32, compiled", "floor float32"),
        ("the same, compiled on one thread", "≤ 2.5×",
         "pinhole float32, compiled, one thread", "floor float32"),
        ("the same, NumPy route (`PFIELDS_COMPILED=0`)", "≤ 2.5×",
         "pinhole float32", "floor float32"),
        ("warped pinhole float32 field × the floor (same kernel): compiled", "—",
         "warped pinhole float32, compiled", "floor float32"),
        ("the same, NumPy route", "—", "warped pinhole float32", "floor float32"),
        ("unified: float64 time / float32 time, 1920×1080", "≥ 1.3×",
         "unified float64", "unified float32"),
        ("`Homography.field` float32 × `cv2.warpPerspective` float32 ×3 (1920×1080)", "≤ 2×",
         "Homography.field float32", "cv2.warpPerspective float32 ×3"),
    ]  # fmt: skip
    rows = [
        [what, f"{ratio(cpu, a, b):.2f}×", f"{ratio(wall, a, b):.2f}×", target]
        for what, target, a, b in targets
    ]
    name = "calibrate, noisy 320², every pixel"
    rows.append(
        [
            "noisy `calibrate` at 320², every pixel (ms)",
            f"{statistics.median(cpu[name]):.0f} ms",
            f"{statistics.median(wall[name]):.0f} ms",
            "≤ 60 ms",
        ]
    )
    print(table(["target", "CPU, median of rounds", "wall, median of rounds", "target"], rows))


def threads(repeat: int) -> None:
    """``--threads``: the pinhole field with the compiled kernel on one thread and in bands
    of rows on two and three (``set_num_threads``), rounds taking turns."""
    if KERNELS.module() is None:
        print(compiled_route())
        return
    cam = cameras(WIDTH, HEIGHT)["pinhole"]

    def field(dtype: type) -> Callable[[], object]:
        return lambda: pf.perspective_field(cam, dtype=dtype)

    functions: dict[str, Callable[[], object]] = {}
    for dtype in (np.float32, np.float64):
        name = np.dtype(dtype).name
        functions[f"floor {name}"] = lambda dtype=dtype: floor(WIDTH, HEIGHT, dtype)
        for count in (1, 2, 3):
            label = "one thread" if count == 1 else f"{count} threads"
            functions[f"pinhole {name}, {label}"] = on_threads(count, field(dtype))
    cpu, wall, load = rounds(functions, repeat)
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    print(f"{WIDTH}×{HEIGHT}, {repeat} rounds taking turns; uptime: {load}\n")
    rows = []
    for name in functions:
        floor_name = f"floor {name.split()[1].rstrip(',')}" if name.startswith("pinhole") else name
        per_round = [a / b for a, b in zip(wall[name], wall[floor_name], strict=True)]
        per_round_cpu = [a / b for a, b in zip(cpu[name], cpu[floor_name], strict=True)]
        rows.append(
            [
                name,
                f"{statistics.median(cpu[name]):.2f}",
                f"{statistics.median(wall[name]):.2f}",
                f"{statistics.median(per_round_cpu):.2f}×",
                f"{statistics.median(per_round):.2f}×",
            ]
        )
    header = ["case", "CPU ms", "wall ms", "× floor, CPU", "× floor, wall"]
    print(table(header, rows))


def _callgrind(case: str, repeat: int) -> int:
    """Instructions of ``repeat`` calls of ``case`` at 320×240 (with start-up and warm-up)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                sys.executable,
                __file__,
                "--case",
                case,
                "--repeat",
                str(repeat),
                "--size",
                "320x240",
            ],
            check=True,
            capture_output=True,
        )
        for line in out.read_text().splitlines():
            if line.startswith("summary:") or line.startswith("totals:"):
                return int(line.split()[1])
    raise RuntimeError("no callgrind summary")


def instructions() -> None:
    """Instructions per field (the difference of 3 and 1 calls, halved) at 320×240."""
    names = ["pinhole float32", *(f"{n} float32" for n in lenses(2, 2)), "unified float32"]
    names.append("pinhole float32, compiled")
    counts = {n: (_callgrind(n, 3) - _callgrind(n, 1)) / 2 for n in names}
    rows = [
        [n, f"{c / 1e6:.1f}", f"{c / counts['pinhole float32']:.2f}"] for n, c in counts.items()
    ]
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    print("320×240, valgrind --tool=callgrind\n")
    print(table(["case", "M instructions per field", "× pinhole"], rows))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--sizes", action="store_true", help="the full table with memory")
    parser.add_argument("--case", help="run only this case (for callgrind)")
    parser.add_argument("--size", default=f"{WIDTH}x{HEIGHT}", help="WxH of --case")
    parser.add_argument("--instructions", action="store_true", help="callgrind counts")
    parser.add_argument("--lenses", action="store_true", help="the lens models' CPU table")
    parser.add_argument("--carried", action="store_true", help="issue 24's carried-over rows")
    parser.add_argument("--threads", action="store_true", help="compiled: 1 thread vs prange")
    args = parser.parse_args()
    if args.case:
        w, h = (int(v) for v in args.size.split("x"))
        function = cases(w, h)[args.case]
        for _ in range(args.repeat):
            function()
    elif args.instructions:
        instructions()
    elif args.lenses:
        lens_table(args.repeat)
    elif args.carried:
        carried(args.repeat)
    elif args.threads:
        threads(args.repeat)
    elif args.sizes:
        sizes()
    else:
        paired(args.repeat)
