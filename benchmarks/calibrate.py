"""Calibration benchmark: accuracy and speed of ``pfields.calibration`` (three studies).

1. Clean fields: random pinhole cameras at 320×320 (roll U[−45°, 45°], pitch U[−80°, 80°],
   vfov U[30°, 120°], principal point offset U[−0.3, 0.3] of the size), float64 fields:
   worst errors and time per calibration. Also the unified and equirectangular models.
2. Noisy fields (``pfields.calibration.perturb_field``: smooth Gaussian noise of 2°,
   σ = 8 px, and 5% outliers): median / 90th percentile / worst errors, for the default
   (Huber, principal point estimated), ``loss="linear"``, the centred variant, and two
   references (the principal point held at the true one; white instead of smooth noise).
3. Cropped cameras: crops of large images with the principal point far from the crop's
   centre; the centred variant's bias against the default.

Run: ``python benchmarks/calibrate.py [--count 200] [--seed 0]``.

OpenBLAS threads are set to 1 unless ``OPENBLAS_NUM_THREADS`` is already set: scipy's
solver takes a thin SVD of the Jacobian each iteration, which is several times slower
with two threads on a 2-core VM than with one.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scipy

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.cameras import centered_vfov

SIZE = 320
COLUMNS = ("roll", "pitch", "vfov", "cx", "cy")


def random_pinholes(count: int, rng: np.random.Generator, size: int = SIZE) -> list[pf.Pinhole]:
    out = []
    for _ in range(count):
        out.append(
            pf.Pinhole.from_degrees(
                size,
                size,
                vfov_deg=rng.uniform(30, 120),
                roll_deg=rng.uniform(-45, 45),
                pitch_deg=rng.uniform(-80, 80),
                cx=size / 2 + rng.uniform(-0.3, 0.3) * size,
                cy=size / 2 + rng.uniform(-0.3, 0.3) * size,
            )
        )
    return out


def errors(est: pf.Camera | None, cam: pf.Camera) -> list[float]:
    """|Δroll|, |Δpitch|, |Δvfov| in degrees, |Δcx|/W, |Δcy|/H."""
    if est is None:
        return [math.inf] * 5
    d = math.degrees
    return [
        d(abs(math.remainder(est.roll - cam.roll, 2 * math.pi))),
        d(abs(est.pitch - cam.pitch)),
        d(abs(centered_vfov(est) - centered_vfov(cam))),
        abs(est.cx - cam.cx) / cam.width,  # type: ignore[attr-defined]
        abs(est.cy - cam.cy) / cam.height,  # type: ignore[attr-defined]
    ]


def paper_start(field: pf.PerspectiveField) -> pf.Pinhole:
    """The paper's initialisation: roll from the centre up vector, pitch from the centre
    latitude, vfov from the top-minus-bottom latitude of the centre column; centred."""
    h, w = field.shape
    i, j = h // 2, w // 2
    ux, uy = field.up[i, j]
    roll = math.atan2(-ux, -uy)
    pitch = float(field.latitude[i, j])
    span = float(field.latitude[0, j] - field.latitude[h - 1, j]) * h / (h - 1)
    vfov = span if 0.05 < span < math.radians(170) else math.radians(60)
    return pf.Pinhole.from_fov(w, h, vfov, roll=roll, pitch=pitch)


def header(title: str) -> None:
    print(f"\n## {title}\n")


def table(rows: list[tuple[str, np.ndarray, list[float]]], *, stats: tuple[str, ...]) -> None:
    names = "| variant | stat | roll ° | pitch ° | vfov ° | cx /W | cy /H | ms (median) |"
    print(names)
    print("|" + "---|" * 8)
    for name, e, times in rows:
        for stat in stats:
            if stat == "median":
                v = np.median(e, axis=0)
            elif stat == "p90":
                v = np.percentile(e, 90, axis=0)
            else:
                v = e.max(axis=0)
            ms = f"{1000 * float(np.median(times)):.1f}" if stat == stats[0] else ""
            cells = " | ".join(f"{x:.3g}" for x in v)
            print(f"| {name} | {stat} | {cells} | {ms} |")


def study_clean(cams: list[pf.Pinhole]) -> None:
    header(f"1. Clean fields: {len(cams)} pinhole cameras, {SIZE}×{SIZE}, float64")
    e, times = [], []
    fail = 0
    for cam in cams:
        field = pf.perspective_field(cam)
        t = time.perf_counter()
        res = calibrate(field)
        times.append(time.perf_counter() - t)
        fail += not res.success
        e.append(errors(res.camera, cam))
    arr = np.array(e)
    table([("pinhole (default)", arr, times)], stats=("max",))
    t = np.array(times) * 1000
    print(
        f"\ntime per calibration: median {np.median(t):.1f} ms, p90 "
        f"{np.percentile(t, 90):.1f} ms, max {t.max():.1f} ms; failures {fail}"
    )
    # the other models, on 20 of the cameras
    rng = np.random.default_rng(1)
    rows = []
    for model in ("unified", "equirectangular"):
        e, times = [], []
        for cam0 in cams[:20]:
            if model == "unified":
                cam: pf.Camera = pf.UnifiedSpherical.from_fov(
                    SIZE,
                    SIZE,
                    centered_vfov(cam0),
                    xi=float(rng.uniform(0, 1.2)),
                    roll=cam0.roll,
                    pitch=cam0.pitch,
                    cx=cam0.cx,
                    cy=cam0.cy,
                )
            else:
                f = SIZE / centered_vfov(cam0)
                cam = pf.Equirectangular(
                    SIZE, SIZE, f, f, SIZE / 2, cam0.cy, roll=cam0.roll, pitch=cam0.pitch
                )
            field = pf.perspective_field(cam)
            t0 = time.perf_counter()
            res = calibrate(field, model=model)  # type: ignore[arg-type]
            times.append(time.perf_counter() - t0)
            e.append(errors(res.camera, cam) if res.success else [math.inf] * 5)
        rows.append((model, np.array(e), times))
    print()
    table(rows, stats=("max",))


def study_noisy(cams: list[pf.Pinhole], seed: int) -> None:
    header(f"2. Noisy fields: {len(cams)} cameras, smooth noise 2° (σ = 8 px), 5% outliers")
    fields = [
        perturb_field(pf.perspective_field(c), np.random.default_rng(seed + 1000 + i))
        for i, c in enumerate(cams)
    ]
    white = [
        perturb_field(pf.perspective_field(c), np.random.default_rng(seed + 1000 + i), sigma_px=0)
        for i, c in enumerate(cams)
    ]
    variants = [
        ("default (huber, pp estimated)", fields, {}, False),
        ("loss='linear'", fields, {"loss": "linear"}, False),
        ("loss='cauchy'", fields, {"loss": "cauchy"}, False),
        ("centred (pp fixed at centre)", fields, {"estimate_principal_point": False}, False),
        ("reference: pp fixed at truth", fields, {"estimate_principal_point": False}, True),
        ("start: paper's heuristic", fields, {"initial": "paper"}, False),
        ("reference: white noise, default", white, {}, False),
    ]
    rows = []
    for name, data, kwargs, oracle in variants:
        e, times = [], []
        for cam, field in zip(cams, data, strict=True):
            extra = dict(kwargs)
            if oracle:
                extra["initial"] = cam
            elif extra.get("initial") == "paper":
                extra["initial"] = paper_start(field)
            t = time.perf_counter()
            res = calibrate(field, **extra)  # type: ignore[arg-type]
            times.append(time.perf_counter() - t)
            e.append(errors(res.camera, cam))
        arr = np.array(e)
        rows.append((name, arr, times))
    table(rows, stats=("median", "p90", "max"))
    print()
    for name, arr, _ in rows:
        bad = int(np.sum((arr[:, 0] > 2) | (arr[:, 1] > 2)))
        flips = int(np.sum(arr[:, 0] > 90))
        print(
            f"- {name}: {bad} of {len(arr)} cameras with a roll or pitch error > 2°, "
            f"{flips} with roll off by more than 90°"
        )
    # where the large errors are: by |pitch|
    arr = rows[0][1]
    pitch = np.degrees(np.abs([c.pitch for c in cams]))
    print("\ndefault, median errors by |pitch|:\n")
    print("| abs(pitch) | cameras | roll ° | pitch ° | vfov ° | cx /W | cy /H |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi in ((0, 30), (30, 60), (60, 80)):
        sel = (pitch >= lo) & (pitch < hi)
        v = np.median(arr[sel], axis=0)
        print(f"| {lo}–{hi}° | {int(sel.sum())} | " + " | ".join(f"{x:.3g}" for x in v) + " |")


def study_crops(count: int, seed: int) -> None:
    header("3. Cropped cameras: 240×240 crops of 640×480 images, principal point off-centre")
    rng = np.random.default_rng(seed + 7)
    rows = []
    results: dict[str, list[list[float]]] = {}
    times: dict[str, list[float]] = {}
    offsets = []
    for i in range(count):
        big = pf.Pinhole.from_degrees(
            640,
            480,
            vfov_deg=rng.uniform(45, 90),
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-45, 45),
        )
        x0, y0 = int(rng.integers(0, 400)), int(rng.integers(0, 240))
        cam = pf.Pinhole(240, 240, big.fx, big.fy, big.cx - x0, big.cy - y0, big.roll, big.pitch)
        offsets.append(math.hypot(cam.cx - 120, cam.cy - 120) / 240)
        clean = pf.perspective_field(big)[y0 : y0 + 240, x0 : x0 + 240]
        noisy = perturb_field(clean, np.random.default_rng(seed + 5000 + i))
        for name, field, kwargs in (
            ("clean, centred", clean, {"estimate_principal_point": False}),
            ("clean, default", clean, {}),
            ("noisy, centred", noisy, {"estimate_principal_point": False}),
            ("noisy, default", noisy, {}),
        ):
            t = time.perf_counter()
            res = calibrate(field, **kwargs)  # type: ignore[arg-type]
            times.setdefault(name, []).append(time.perf_counter() - t)
            results.setdefault(name, []).append(errors(res.camera, cam))
    for name, e in results.items():
        rows.append((name, np.array(e), times[name]))
    print(
        f"principal point offset from the crop centre: median {np.median(offsets):.2f}, "
        f"max {np.max(offsets):.2f} of the size\n"
    )
    table(rows, stats=("median", "max"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200, help="cameras per study")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("# pfields.calibration benchmark\n")
    print(
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
        f"{scipy.__version__}, {platform.machine()}, {os.cpu_count()} cores, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    rng = np.random.default_rng(args.seed)
    cams = random_pinholes(args.count, rng)
    calibrate(pf.perspective_field(cams[0]))  # warm up (imports)
    study_clean(cams)
    study_noisy(cams, args.seed)
    study_crops(max(20, args.count // 4), args.seed)


if __name__ == "__main__":
    main()
