"""Benchmark: panorama rendering and dataset throughput.

    python benchmarks/render.py [--repeats 30] [--panoramas 16]

A 640×480 view (pinhole, vfov 60°, roll 12°, pitch 20°, yaw 0.8) from a 2048×1024 RGB
uint8 panorama: map building and remapping separately (cached maps with float and with
fixed-point tables, taking turns), and beside py360convert.e2p
(when installed) for the same view, once with new view parameters every call (e2p then
builds its maps) and once with repeated parameters (e2p's lru_cache holds the maps).
Then the dataset command's throughput at 320×320 views (4 per panorama, the command's
default), including reading the panoramas, fields and all file writes, in one process
with OpenCV on one thread (views per second per core) and with two worker processes.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

import pfields as pf
from pfields import dataset as ds


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def cached_render(pano: np.ndarray, maps: pf.panorama.RenderMaps,
                  fixed: pf.panorama.RenderMaps, repeats: int) -> None:  # fmt: skip
    """Float against fixed-point tables, taking turns; ratios per round (load-robust).

    OpenCV on one thread: the question is the work per core (on a shared machine the
    wake-ups of OpenCV's worker threads dominate the medians otherwise).
    """
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    functions = {
        ("linear", "float"): lambda: maps.apply(pano),
        ("linear", "fixed point"): lambda: fixed.apply(pano),
        ("cubic", "float"): lambda: maps.apply(pano, interpolation="cubic"),
        ("cubic", "fixed point"): lambda: fixed.apply(pano, interpolation="cubic"),
    }
    for function in functions.values():
        function()
    times: dict[tuple[str, str], list[float]] = {key: [] for key in functions}
    for _ in range(repeats):
        for key, function in functions.items():
            start = time.perf_counter()
            function()
            times[key].append(1e3 * (time.perf_counter() - start))
    cv2.setNumThreads(threads)
    print("| cached view (maps.apply, 1 thread), tables | median ms | min ms | float / this |")
    print("|---|---:|---:|---:|")
    for (interpolation, kind), ts in times.items():
        base = times[(interpolation, "float")]
        speedup = statistics.median(b / t for b, t in zip(base, ts, strict=True))
        print(f"| {interpolation}, {kind} | {statistics.median(ts):.2f} | {min(ts):.2f} "
              f"| {speedup:.2f} |")  # fmt: skip
    print()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--panoramas", type=int, default=16)
    args = parser.parse_args()
    repeats = args.repeats

    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, roll_deg=12, pitch_deg=20)
    fisheye = pf.UnifiedSpherical.from_fov(640, 480, math.radians(150), xi=0.9, roll=0.2, pitch=0.3)
    yaw = 0.8
    maps = pf.render_maps(cam, pano.shape[:2], yaw=yaw)
    fixed = pf.render_maps(cam, pano.shape[:2], yaw=yaw, fixed_point=True)
    counter = iter(range(10**9))

    def new_yaw() -> float:
        return yaw + 1e-4 * next(counter)

    rows: list[tuple[str, float]] = [
        ("synthetic_panorama 2048×1024", median_ms(lambda: pf.synthetic_panorama(2048, 1024), 5)),
        ("render_maps (pinhole, new view)", median_ms(
            lambda: pf.render_maps(cam, pano.shape[:2], yaw=new_yaw()), repeats)),
        ("render_maps (unified fisheye, new view)", median_ms(
            lambda: pf.render_maps(fisheye, pano.shape[:2], yaw=new_yaw()), repeats)),
        ("render_maps (pinhole, new view, fixed_point=True)", median_ms(
            lambda: pf.render_maps(cam, pano.shape[:2], yaw=new_yaw(), fixed_point=True),
            repeats)),
        ("maps.apply (remap only, linear)", median_ms(lambda: maps.apply(pano), repeats)),
        ("maps.apply (remap only, cubic)", median_ms(
            lambda: maps.apply(pano, interpolation="cubic"), repeats)),
        ("render (new view = maps + remap)", median_ms(
            lambda: pf.render(pano, cam, yaw=new_yaw()), repeats)),
    ]  # fmt: skip
    try:
        import py360convert
    except ImportError:
        py360convert = None
    if py360convert is not None:
        hfov = math.degrees(2 * math.atan(640 / 2 / cam.fx))

        def e2p(u_deg: float) -> object:
            return py360convert.e2p(pano, (hfov, 60.0), u_deg, 20.0, (480, 640), 12.0)

        rows.append(("py360convert.e2p, new view", median_ms(
            lambda: e2p(math.degrees(new_yaw())), repeats)))  # fmt: skip
        rows.append(("py360convert.e2p, cached view", median_ms(lambda: e2p(45.0), repeats)))

    # Dataset throughput.
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "panoramas"
        source.mkdir()
        for seed in range(args.panoramas):
            pf.write_image(source / f"p{seed}.png", pf.synthetic_panorama(2048, 1024, seed=seed))
        config = ds.DatasetConfig(views_per_panorama=4, width=320, height=320)
        views = 4 * args.panoramas
        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        start = time.perf_counter()
        ds.generate(config, source, Path(tmp) / "one", workers=1, progress=False)
        one = time.perf_counter() - start
        cv2.setNumThreads(threads)
        start = time.perf_counter()
        ds.generate(config, source, Path(tmp) / "two", workers=2, progress=False)
        two = time.perf_counter() - start

    print(f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__}"
          f"{', py360convert ' + py360convert.__version__ if py360convert else ''}, "
          f"{platform.machine()}, OpenCV threads {threads}")  # fmt: skip
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print()
    cached_render(pano, maps, fixed, 3 * repeats)
    print("| 640×480 view from 2048×1024 RGB uint8 | median ms |")
    print("|---|---:|")
    for name, ms in rows:
        print(f"| {name} | {ms:.2f} |")
    print()
    print("| dataset, 320×320 views, 4 per 2048×1024 PNG panorama | views/s |")
    print("|---|---:|")
    print(f"| 1 process, OpenCV 1 thread (per core) | {views / one:.1f} |")
    print(f"| 2 worker processes (start-up included) | {views / two:.1f} |")


if __name__ == "__main__":
    main()
