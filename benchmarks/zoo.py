"""Benchmark: the whole table of issue 24 in one run — ``python benchmarks/zoo.py [--quick]``.

Every row is a pair measured in rounds that take turns (as ``benchmarks/fields.py``): per
round each case runs once, and a row's ratio is the median over the rounds of its time
divided by its reference's time in the same round, so load from other processes hits both
alike. At 1280×720:

- the field of each of the 11 non-pinhole COLMAP models (float32) against the pinhole
  field (float32) on its NumPy route (``PFIELDS_COMPILED=0``: the ratios mean what they
  meant before the compiled kernels), and the pinhole field on its compiled route (numba
  installed) against the same;
- the undistortion maps, ``pf.reproject_maps(camera, pf.undistorted(camera))``, of an
  OPENCV camera against ``cv2.initUndistortRectifyMap`` and of an OPENCV_FISHEYE camera
  against ``cv2.fisheye.initUndistortRectifyMap`` (``CV_32FC1``, OpenCV's default thread
  count), and the largest difference of the maps where pfields' are valid;
- unprojecting every pixel of the OPENCV camera against ``cv2.undistortPoints`` run to the
  same accuracy (20 iterations, eps 1e-12), and kornia's ``undistort_points`` (float64, 20
  iterations) when kornia is installed.

``--quick``: 2 rounds (a smoke run); ``--rounds N`` otherwise (default 7). ``--maps``: only
the map rows — OPENCV's on every route: the compiled kernel (numba installed) on the
default threads and on one, and the NumPy route (``PFIELDS_COMPILED=0``: OpenCV's table
and pfields' validity); OPENCV_FISHEYE's compiled and NumPy routes — with their CPU-time
ratios beside the wall-clock ones (the CPU time of the process, OpenCV's and pfields'
threads included: the work, less dependent on the load) and the ratio of the fastest
rounds' wall clocks (each case's least preempted round: under load closer to the quiet
machine's ratio than the median), then the stages of each (CPU ms, the same rounds):
OpenCV's own call writing into pfields' tables, the lens' block (the tables and the
validity; each lens' on every route), ``reproject_maps``, the first read of
``map_x, map_y`` (derived from OpenCV's tables on demand) and ``apply`` against
``cv2.remap`` of an RGB uint8 image. ``--fields``: the field rows alone (no OpenCV or kornia
rows), and for the models with tangential or prism terms the float32 field's largest
difference from the float64 field (up vector and latitude, radians; the bound is 1e-5) and
whether the validity masks are equal.

``--small``: the camera layer's fixed cost per call (issue 25): for a 320×240 camera of
every model, on the 336 pixels of a 24×14 lattice (the size of calibration's start grid,
where an evaluation is its fixed cost), the CPU µs of building the camera from its own
checked values (calibration's ``Problem.camera_of``), of unprojecting the pixels with a
camera already used (``_unproject_c``; its per-camera domain kept) and with a new one,
of the differential at five times as many rays (calibration's stacked ``_along_many``),
of one distortion call with its Jacobian (one warm Newton step's kernel) and of the
public ``perspective_at``; the best of 5 repeats. ``--small --instructions CALLS``: the
same operations' instruction counts under callgrind (``CALLS`` calls each after a
warm-up; independent of the machine's load).
"""

from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import callgrind_parts, compiled_route, machine, numpy_route, on_threads, table

import pfields as pf

WIDTH, HEIGHT = 1280, 720
POSE = {"roll": 0.2, "pitch": 0.4}
WIDE = math.radians(150)
#: cv2.undistortPoints run to the accuracy of pfields' unprojection.
CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-12)


def models(w: int, h: int) -> dict[str, pf.Camera]:
    """The 11 non-pinhole COLMAP models of the issue's table, as pfields cameras."""
    division = pf.Division.from_fov(w, h, WIDE, k1=-0.2, **POSE)
    return {
        "SIMPLE_DIVISION": division,
        "DIVISION": division.replace(fy=1.02 * division.fx, cx=0.49 * w),
        "EUCM": pf.EnhancedUnified.from_fov(w, h, WIDE, alpha=0.6, beta=1.1, **POSE),
        "FOV": pf.FieldOfView.from_fov(w, h, WIDE, omega=0.9, **POSE),
        "SIMPLE_RADIAL": pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.1, **POSE),
        "RADIAL": pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.1, k2=0.01, **POSE),
        "OPENCV_FISHEYE": pf.KannalaBrandt.from_fov(
            w, h, WIDE, k1=0.03, k2=-0.005, k3=1e-3, k4=-1e-4, **POSE
        ),
        "OPENCV": opencv_camera(w, h).replace(**POSE),
        "FULL_OPENCV": pf.BrownConrady.from_fov(
            w,
            h,
            1.2,
            k1=-0.1,
            k2=0.01,
            p1=1e-3,
            p2=-1e-3,
            k3=1e-3,
            k4=0.01,
            k5=-1e-3,
            k6=1e-4,
            **POSE,
        ),
        "THIN_PRISM_FISHEYE": pf.ThinPrismFisheye.from_fov(
            w, h, WIDE, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
        "RAD_TAN_THIN_PRISM_FISHEYE": pf.RadTanThinPrismFisheye.from_fov(
            w, h, WIDE, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3, **POSE
        ),
    }


def opencv_camera(w: int, h: int) -> pf.BrownConrady:
    return pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.1, k2=0.01, p1=1e-3, p2=-1e-3)


def fisheye_camera(w: int, h: int) -> pf.KannalaBrandt:
    return pf.KannalaBrandt.from_fov(w, h, WIDE, k1=0.03, k2=-0.005, k3=1e-3, k4=-1e-4)


def opencv_k(camera: pf.IntrinsicCamera) -> np.ndarray:
    """OpenCV's camera matrix: pixel centres at integers (principal point − 0.5)."""
    return np.array(
        [[camera.fx, 0.0, camera.cx - 0.5], [0.0, camera.fy, camera.cy - 0.5], [0.0, 0.0, 1.0]]
    )


Pair = tuple[str, Callable[[], object], str, Callable[[], object], str]


def pairs(w: int, h: int, fields_only: bool = False) -> list[Pair]:
    """``(row, pfields, reference name, reference, target)`` for every row of the table."""
    pinhole = pf.Pinhole.from_fov(w, h, 1.2, **POSE)

    def field(camera: pf.Camera) -> Callable[[], object]:
        return lambda: pf.perspective_field(camera, dtype=np.float32)

    reference = numpy_route(field(pinhole))
    out: list[Pair] = []
    for name, camera in models(w, h).items():
        target = "≤ 6×" if "OPENCV" in name and name != "OPENCV_FISHEYE" else "≤ 3×"
        if "THIN_PRISM" in name:
            target = "≤ 6×"
        out.append(
            (f"field / pinhole field: {name}", field(camera), "pinhole, NumPy", reference, target)
        )
    out.append(
        ("the pinhole field, compiled route", field(pinhole), "pinhole, NumPy", reference, "")
    )
    if fields_only:
        return out
    brown, fish = opencv_camera(w, h), fisheye_camera(w, h)
    brown_dist = np.array([brown.k1, brown.k2, brown.p1, brown.p2])
    fish_dist = np.array([fish.k1, fish.k2, fish.k3, fish.k4])
    size = (w, h)
    opencv_maps = partial(
        cv2.initUndistortRectifyMap,
        opencv_k(brown),
        brown_dist,
        None,
        opencv_k(brown),
        size,
        cv2.CV_32FC1,
    )
    brown_maps = partial(maps_of, brown)
    routes = (
        ("compiled", brown_maps),
        ("compiled, one thread", on_threads(1, brown_maps)),
        ("NumPy route", numpy_route(brown_maps)),
    )
    for route, ours in routes:
        out.append(
            (
                f"undistortion maps OPENCV → undistorted() pinhole, {route}",
                ours,
                "cv2.initUndistortRectifyMap",
                opencv_maps,
                "≤ 1.0×",
            )
        )
    fish_maps = partial(maps_of, fish)
    for route, ours in (("compiled", fish_maps), ("NumPy route", numpy_route(fish_maps))):
        out.append(
            (
                f"undistortion maps OPENCV_FISHEYE → undistorted() pinhole, {route}",
                ours,
                "cv2.fisheye.initUndistortRectifyMap",
                lambda: cv2.fisheye.initUndistortRectifyMap(
                    opencv_k(fish), fish_dist, np.eye(3), opencv_k(fish), size, cv2.CV_32FC1
                ),
                "≤ 1.0×",
            )
        )
    xs, ys = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    pixels = np.stack([xs, ys], axis=-1).reshape(-1, 2)
    cv_pixels = (pixels - 0.5)[:, None].copy()
    out.append(
        (
            "unproject every pixel, OPENCV",
            lambda: brown.unproject(pixels),
            "cv2.undistortPoints (20 it., 1e-12)",
            lambda: cv2.undistortPoints(cv_pixels, opencv_k(brown), brown_dist, criteria=CRITERIA),
            "≤ 0.7×",
        )
    )
    kornia = kornia_unproject(brown, pixels)
    if kornia is not None:
        out.append(
            (
                "kornia undistort_points (float64, 20 it.) / pfields",
                kornia,
                "pfields unproject",
                lambda: brown.unproject(pixels),
                "",
            )
        )
    return out


def maps_of(camera: pf.Camera) -> object:
    """The row's work: the undistortion maps of ``camera`` to its ``undistorted()`` pinhole."""
    return pf.reproject_maps(camera, pf.undistorted(camera))


def kornia_unproject(camera: pf.BrownConrady, pixels: np.ndarray) -> Callable[[], object] | None:
    """kornia's undistortion of the pixels (float64, CPU, 20 iterations), if installed."""
    try:
        import kornia
        import torch
    except ImportError:
        return None
    k = torch.from_numpy(opencv_k(camera))
    dist = torch.tensor([camera.k1, camera.k2, camera.p1, camera.p2], dtype=torch.float64)
    points = torch.from_numpy(pixels - 0.5)
    undistort = kornia.geometry.calibration.undistort_points
    return lambda: undistort(points, k, dist, num_iters=20)


def map_agreement(w: int, h: int) -> str:
    """Largest |pfields − OpenCV| (px) of the maps where pfields' are valid, per route."""
    out = []
    brown, fish = opencv_camera(w, h), fisheye_camera(w, h)
    for name, camera, route, build in (
        ("OPENCV, compiled", brown, maps_of, lambda c: cv2.initUndistortRectifyMap(
            opencv_k(c), np.array([c.k1, c.k2, c.p1, c.p2]), None, opencv_k(c), (w, h),
            cv2.CV_32FC1)),
        ("OPENCV, NumPy route", brown, lambda c: numpy_route(partial(maps_of, c))(), None),
        ("OPENCV_FISHEYE, compiled", fish, maps_of, lambda c: cv2.fisheye.initUndistortRectifyMap(
            opencv_k(c), np.array([c.k1, c.k2, c.k3, c.k4]), np.eye(3), opencv_k(c), (w, h),
            cv2.CV_32FC1)),
        ("OPENCV_FISHEYE, NumPy route", fish, lambda c: numpy_route(partial(maps_of, c))(),
         None),
    ):  # fmt: skip
        maps = route(camera)
        if build is not None:
            cv_x, cv_y = build(camera)
        v = maps.valid
        px = max(
            float(np.abs(maps.map_x[v] - 0.5 - cv_x[v]).max()),
            float(np.abs(maps.map_y[v] - 0.5 - cv_y[v]).max()),
        )
        out.append(f"{name} {px:.1e} px")
    return "maps vs OpenCV where pfields' are valid: " + ", ".join(out)


def map_stages(w: int, h: int) -> dict[str, Callable[[], object]]:
    """The stages of both map rows (see the module docstring), as functions to time."""
    out: dict[str, Callable[[], object]] = {}
    image = np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)
    x, y = np.empty((2, h, w), np.float32)
    for name, camera in (("OPENCV", opencv_camera(w, h)), ("OPENCV_FISHEYE", fisheye_camera(w, h))):
        target = pf.undistorted(camera)
        if isinstance(camera, pf.BrownConrady):
            out[f"{name}: OpenCV's call into pfields' tables"] = partial(
                camera._opencv_table, cv2, target, 0, h, x, y
            )
        block = partial(camera._pinhole_pixels, target, 0, h, x, y)
        out[f"{name}: the lens' block, compiled (tables + validity)"] = block
        out[f"{name}: the lens' block, compiled, one thread"] = on_threads(1, block)
        out[f"{name}: the lens' block, NumPy route (tables + validity)"] = numpy_route(block)
        out[f"{name}: reproject_maps"] = partial(pf.reproject_maps, camera, target)
        out[f"{name}: reproject_maps, then map_x, map_y read"] = partial(
            read_tables, camera, target
        )
        maps = pf.reproject_maps(camera, target)
        out[f"{name}: maps.apply (RGB uint8)"] = partial(maps.apply, image)
        out[f"{name}: cv2.remap (RGB uint8)"] = partial(
            cv2.remap, image, maps._cv_x, maps._cv_y, cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
    return out


def read_tables(camera: pf.Camera, target: pf.Camera) -> object:
    """New maps and their ``map_x, map_y`` (derived from OpenCV's tables when first read)."""
    maps = pf.reproject_maps(camera, target)
    return maps.map_x, maps.map_y


def maps_only(rounds: int) -> None:
    """``--maps``: the map rows with CPU-time ratios, and their stages."""
    rows = [r for r in pairs(WIDTH, HEIGHT) if r[0].startswith("undistortion maps")]
    functions: dict[str, Callable[[], object]] = {}
    for name, ours, ref_name, ref, _ in rows:
        functions[name] = ours
        functions[ref_name] = ref
    stages = map_stages(WIDTH, HEIGHT)
    functions.update(stages)
    for function in functions.values():
        function()
    before = uptime()
    wall: dict[str, list[float]] = {name: [] for name in functions}
    cpu: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(rounds):
        for name, function in functions.items():
            c0, t0 = time.process_time(), time.perf_counter()
            function()
            wall[name].append(1e3 * (time.perf_counter() - t0))
            cpu[name].append(1e3 * (time.process_time() - c0))
    after = uptime()

    def ratio(a: list[float], b: list[float]) -> str:
        per_round = [x / y for x, y in zip(a, b, strict=True)]
        return f"{statistics.median(per_round):.2f}× ({min(per_round):.2f}–{max(per_round):.2f})"

    out = []
    for name, _, ref_name, _, target in rows:
        out.append(
            [
                name,
                f"{statistics.median(wall[name]):.1f} / {statistics.median(cpu[name]):.1f}",
                f"{ref_name} {statistics.median(wall[ref_name]):.1f} / "
                f"{statistics.median(cpu[ref_name]):.1f}",
                ratio(wall[name], wall[ref_name]),
                f"{min(wall[name]) / min(wall[ref_name]):.2f}×",
                ratio(cpu[name], cpu[ref_name]),
                target,
            ]
        )
    print(f"Machine: {machine()}; pfields {pf.__version__}; OpenCV {cv2.__version__} "
          f"({cv2.getNumThreads()} threads); {compiled_route()}")  # fmt: skip
    print(f"{WIDTH}×{HEIGHT}, {rounds} rounds taking turns")
    print(f"uptime before: {before}\nuptime after:  {after}\n")
    header = ["work", "pfields ms wall / CPU", "reference ms wall / CPU", "wall ratio"]
    header += ["best wall / best wall", "CPU ratio"]
    print(table([*header, "target"], out))
    stage_rows = [
        [name, f"{statistics.median(cpu[name]):.2f}", f"{statistics.median(wall[name]):.2f}"]
        for name in stages
    ]
    print()
    print(table(["stage (same rounds)", "CPU ms", "wall ms"], stage_rows))
    print("\n" + map_agreement(WIDTH, HEIGHT))


#: The models whose field inverts a 2-D distortion (tangential or prism terms).
PLANAR = ("OPENCV", "FULL_OPENCV", "THIN_PRISM_FISHEYE", "RAD_TAN_THIN_PRISM_FISHEYE")


def float32_accuracy(w: int, h: int) -> list[list[str]]:
    """Per 2-D model: the float32 field against the float64 one (radians), same validity."""
    rows = []
    cameras = models(w, h)
    for name in PLANAR:
        f64 = pf.perspective_field(cameras[name])
        f32 = pf.perspective_field(cameras[name], dtype=np.float32)
        v = f64.valid
        a, b = f32.up[v].astype(np.float64), f64.up[v]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        up = float(np.abs(np.arctan2(cross, (a * b).sum(axis=-1))).max())
        lat = float(np.abs(f32.latitude[v] - f64.latitude[v]).max())
        same = bool(np.array_equal(f32.valid, v))
        rows.append([name, f"{up:.1e}", f"{lat:.1e}", "yes" if same else "NO", f"{v.mean():.4f}"])
    return rows


# -- the camera layer's fixed cost (--small) --------------------------------------------------

#: The lattice of ``--small`` (24×14 = 336 pixels: calibration's start grid).
SMALL_GRID = (24, 14)
#: The operations of ``--small``, in the table's order.
SMALL_OPERATIONS = (
    "camera",
    "unproject",
    "new camera + unproject",
    "differential ×5",
    "distortion + Jacobian",
    "perspective_at",
)


def small_cases() -> list[tuple[str, str, Callable[[], object]]]:
    """``(model, operation, function)`` of ``--small`` (module docstring)."""
    w, h = 320, 240
    nx, ny = SMALL_GRID
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * w / nx, (np.arange(ny) + 0.5) * h / ny)
    x, y = gx.ravel(), gy.ravel()
    xy = np.stack([x, y], axis=-1)
    cameras = {"PINHOLE": pf.Pinhole.from_fov(w, h, 1.2, **POSE), **models(w, h)}
    out: list[tuple[str, str, Callable[[], object]]] = []
    for name, cam in cameras.items():
        values = {n: getattr(cam, n) for n in cam._batch_fields()}
        model: Any = type(cam)
        rx, ry, rz, _ = cam._unproject_c(x, y)
        s5 = [np.tile(r, 5) for r in (rx, ry, rz)]
        x5, y5 = np.tile(x, 5), np.tile(y, 5)
        t5 = (-s5[2], np.zeros_like(s5[0]), s5[0])  # ⊥ s
        ops: list[tuple[str, Callable[[], object]]] = [
            ("camera", partial(model, w, h, **values)),
            ("unproject", partial(cam._unproject_c, x, y)),
            ("new camera + unproject", lambda m=model, v=values: m(w, h, **v)._unproject_c(x, y)),
            ("differential ×5", partial(cam._differential_c, x5, y5, *s5, *t5)),
        ]
        to_plane = getattr(cam, "_to_plane", None)
        if to_plane is not None:
            u, v, _ = to_plane(rx, ry, rz)
            ops.append(("distortion + Jacobian", partial(cam._distort, u, v, jacobian=True)))
        ops.append(("perspective_at", partial(pf.perspective_at, cam, xy)))
        out += [(name, op, function) for op, function in ops]
    return out


def small(repeat: int) -> None:
    """The ``--small`` table: CPU µs a call, the best of ``repeat`` runs."""
    rows: dict[str, dict[str, str]] = {}
    before = uptime()
    for name, op, function in small_cases():
        function()  # caches, imports
        calls = 1
        while True:  # enough calls for ~20 ms a run
            start = time.process_time()
            for _ in range(calls):
                function()
            spent = time.process_time() - start
            if spent > 0.02 or calls >= 1 << 14:
                break
            calls *= 2
        best = spent
        for _ in range(repeat - 1):
            start = time.process_time()
            for _ in range(calls):
                function()
            best = min(best, time.process_time() - start)
        rows.setdefault(name, {})[op] = f"{1e6 * best / calls:.0f}"
    _small_table(
        rows, f"CPU µs a call, best of {repeat}; uptime before: {before}, after: {uptime()}"
    )


def _small_table(rows: dict[str, dict[str, str]], note: str) -> None:
    ops = SMALL_OPERATIONS
    print(f"Machine: {machine()}; pfields {pf.__version__}; {compiled_route()}")
    nx, ny = SMALL_GRID
    print(f"320×240 cameras, {nx * ny} pixels; {note}\n")
    body = [[name, *(cells.get(op, "") for op in ops)] for name, cells in rows.items()]
    print(table(["model", *ops], body))


def _small_child(calls: int) -> None:
    """Under callgrind (``small_instructions``): each operation's calls between two dumps."""
    import os

    for _, _, function in small_cases():
        function()  # the warm-up, before the dump
        os.getpriority(os.PRIO_PROCESS, 0)
        for _ in range(calls):
            function()
        os.getpriority(os.PRIO_PROCESS, 0)


def small_instructions(calls: int) -> None:
    """The ``--small`` table in instructions a call (callgrind)."""
    totals = callgrind_parts([__file__, "--small-child", str(calls)])
    rows: dict[str, dict[str, str]] = {}
    # two parts an operation: its warm-up (with what came before), its calls
    for (name, op, _), count in zip(small_cases(), totals[1::2], strict=False):
        rows.setdefault(name, {})[op] = f"{count / calls / 1e3:.0f}"
    _small_table(rows, f"k instructions a call (callgrind, {calls} calls after a warm-up)")


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="2 rounds (a smoke run)")
    parser.add_argument("--maps", action="store_true", help="the map rows and their stages")
    parser.add_argument("--fields", action="store_true", help="the field rows only")
    parser.add_argument("--small", action="store_true", help="the fixed cost at 336 pixels")
    parser.add_argument("--instructions", type=int, default=0, help="with --small: callgrind")
    parser.add_argument("--small-child", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.small_child:
        _small_child(args.small_child)
        return
    if args.small:
        if args.instructions:
            small_instructions(args.instructions)
        else:
            small(5 if args.quick else args.rounds)
        return
    rounds = 2 if args.quick else args.rounds
    if args.maps:
        maps_only(rounds)
        return
    rows = pairs(WIDTH, HEIGHT, args.fields)
    functions: dict[str, Callable[[], object]] = {}
    for name, ours, ref_name, ref, _ in rows:
        functions[name] = ours
        functions.setdefault(ref_name, ref)
    for function in functions.values():  # warm-up: caches, imports, thread pools
        function()
    before = uptime()
    times: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(rounds):
        for name, function in functions.items():
            start = time.perf_counter()
            function()
            times[name].append(1e3 * (time.perf_counter() - start))
    after = uptime()
    out = []
    for name, _, ref_name, _, target in rows:
        per_round = [a / b for a, b in zip(times[name], times[ref_name], strict=True)]
        ratio = statistics.median(per_round)
        met = ""
        if target:
            bound = float(target.strip("≤ ×"))
            met = "yes" if ratio <= bound else "no"
        out.append(
            [
                name,
                f"{statistics.median(times[name]):.1f}",
                f"{ref_name} {statistics.median(times[ref_name]):.1f}",
                f"{ratio:.2f}× ({min(per_round):.2f}–{max(per_round):.2f})",
                target,
                met,
            ]
        )
    print(f"Machine: {machine()}; pfields {pf.__version__}; OpenCV {cv2.__version__} "
          f"({cv2.getNumThreads()} threads); {compiled_route()}")  # fmt: skip
    print(f"{WIDTH}×{HEIGHT}, {rounds} rounds taking turns")
    print(f"uptime before: {before}\nuptime after:  {after}\n")
    header = ["work", "pfields ms", "reference ms", "ratio (median, range)", "target", "met"]
    print(table(header, out))
    if args.fields:
        header = ["float32 field vs float64", "up, rad", "latitude, rad", "same validity", "valid"]
        print("\n" + table(header, float32_accuracy(WIDTH, HEIGHT)))
        return
    print("\n" + map_agreement(WIDTH, HEIGHT))


if __name__ == "__main__":
    main()
