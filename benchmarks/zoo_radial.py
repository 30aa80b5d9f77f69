"""Issue 24's radial rows: ``python benchmarks/zoo_radial.py [--repeat N] [--size WxH]``.

The float32 field of each radially symmetric COLMAP model (and pfields' unified and double
sphere) at 1280×720 against the pinhole's, in paired rounds that take turns (one call of
each case per round, so that load from other processes hits all of them alike). The table
gives the median and minimum milliseconds and the median over rounds of each round's ratio
to the pinhole field. The target of issue 24 is ≤ 3× for every COLMAP row.

``--cold``: every round takes a new camera (its principal point moved by a micro-pixel), so
that each field pays for the per-camera work too (the lift's table of the table models).
``--case NAME --repeat 1 --size 320x240`` runs one case only (e.g. under
``valgrind --tool=callgrind``, whose instruction counts do not depend on the load);
``--instructions``: every model's instructions per 320×240 field under callgrind (the
difference of 4 and 2 fields of one camera, halved: a table model builds its table on a
camera's second field of a small image) and the ratio to the pinhole's (slow).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, table

import pfields as pf
from pfields.interop import colmap

WIDTH, HEIGHT = 1280, 720
#: Orientation of every benchmarked camera.
POSE = {"roll": 0.2, "pitch": 0.4}
#: COLMAP model and parameters at 1280×720 (scaled with the size): a 90° pinhole-like
#: lens for the perspective models, a wide-angle lens for the fisheye ones.
MODELS: dict[str, tuple[float, ...]] = {
    "PINHOLE": (640.0, 640.0, 640.0, 360.0),
    "SIMPLE_DIVISION": (560.0, 640.0, 360.0, -0.2),
    "DIVISION": (560.0, 565.0, 641.0, 358.0, -0.2),
    "EUCM": (380.0, 380.0, 640.0, 360.0, 0.6, 1.1),
    "FOV": (420.0, 420.0, 640.0, 360.0, 0.9),
    "SIMPLE_RADIAL": (640.0, 640.0, 360.0, -0.1),
    "RADIAL": (640.0, 640.0, 360.0, -0.1, 0.01),
    "OPENCV_FISHEYE": (400.0, 400.0, 640.0, 360.0, 0.03, -0.005, 1e-3, -1e-4),
}
#: Parameters of COLMAP's models that are pixels (the leading focal lengths and centre).
_PIXELS = {"SIMPLE_DIVISION": 3, "SIMPLE_RADIAL": 3, "RADIAL": 3}


def cameras(w: int, h: int) -> dict[str, pf.IntrinsicCamera]:
    """The benchmarked cameras at ``w × h``."""
    scale = w / WIDTH
    out: dict[str, pf.IntrinsicCamera] = {}
    for name, params in MODELS.items():
        n = _PIXELS.get(name, 4)
        p = [v * scale if i < n else v for i, v in enumerate(params)]
        if name == "PINHOLE":
            p[3] = p[3] / scale * (h / HEIGHT)
        out[name] = colmap.camera_from_colmap(name, w, h, p, **POSE)
    out["unified"] = pf.UnifiedSpherical.from_fov(w, h, 2.6, xi=0.9, **POSE)
    out["double_sphere"] = pf.DoubleSphere.from_fov(w, h, 2.6, xi=-0.2, alpha=0.6, **POSE)
    return out


def paired(w: int, h: int, repeat: int, cold: bool) -> None:
    cams = cameras(w, h)
    for cam in cams.values():
        pf.perspective_field(cam, dtype=np.float32)
    times: dict[str, list[float]] = {name: [] for name in cams}
    for k in range(repeat):
        for name, cam in cams.items():
            if cold:
                cam = cam.replace(cx=cam.cx + 1e-6 * (k + 1))
            start = time.perf_counter()
            pf.perspective_field(cam, dtype=np.float32)
            times[name].append(1e3 * (time.perf_counter() - start))
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Machine: {machine()}; pfields {pf.__version__}")
    kind = "a new camera every round" if cold else "the same cameras"
    print(f"{w}×{h} float32, {repeat} rounds taking turns ({kind}); uptime: {load}\n")
    rows = []
    for name, ts in times.items():
        per_round = [a / b for a, b in zip(ts, times["PINHOLE"], strict=True)]
        target = "≤ 3" if name.isupper() and name != "PINHOLE" else ""
        rows.append(
            [
                name,
                f"{statistics.median(ts):.1f}",
                f"{min(ts):.1f}",
                f"{statistics.median(per_round):.2f}",
                target,
            ]
        )
    print(table(["model", "median ms", "min ms", "× pinhole", "target"], rows))


def _callgrind(case: str, repeat: int) -> int:
    """Instructions of ``repeat`` fields of ``case`` at 320×240 (with start-up)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        command = [sys.executable, __file__, "--case", case, "--repeat", str(repeat)]
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                f"--callgrind-out-file={out}",
                *command,
                "--size",
                "320x240",
            ],
            check=True,
            capture_output=True,
        )
        for line in out.read_text().splitlines():
            if line.startswith(("summary:", "totals:")):
                return int(line.split()[1])
    raise RuntimeError("no callgrind summary")


def instructions() -> None:
    """Instructions per field (the difference of 4 and 2 fields, halved) at 320×240."""
    counts = {n: (_callgrind(n, 4) - _callgrind(n, 2)) / 2 for n in cameras(2, 2)}
    rows = [[n, f"{c / 1e6:.1f}", f"{c / counts['PINHOLE']:.2f}"] for n, c in counts.items()]
    print(f"Machine: {machine()}; pfields {pf.__version__}; 320×240, valgrind --tool=callgrind\n")
    print(table(["model", "M instructions per field", "× pinhole"], rows))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15)
    parser.add_argument("--size", default=f"{WIDTH}x{HEIGHT}", help="WxH")
    parser.add_argument("--case", help="run only this model (for callgrind)")
    parser.add_argument("--cold", action="store_true", help="a new camera every round")
    parser.add_argument("--instructions", action="store_true", help="callgrind counts")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    if args.case:
        camera = cameras(width, height)[args.case]
        for _ in range(args.repeat):
            pf.perspective_field(camera, dtype=np.float32)
    elif args.instructions:
        instructions()
    else:
        paired(width, height, args.repeat, args.cold)
