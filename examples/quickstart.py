"""Quickstart: the Perspective Fields of a few cameras, printed and saved to ``out/``.

Run: ``python examples/quickstart.py [OUT_DIR]``
"""

import math
import sys
import time
from pathlib import Path

import numpy as np

import pfields as pf


def main(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    cameras = {
        "pinhole": pf.Pinhole.from_degrees(
            640, 480, vfov_deg=60, roll_deg=10, pitch_deg=-5, cx=300.0, cy=250.0
        ),
        "fisheye": pf.UnifiedSpherical(
            640, 480, fx=300, fy=300, cx=320, cy=240, xi=0.9, roll=0.1, pitch=0.4
        ),
        "panorama": pf.Equirectangular.panorama(2048, 1024),
    }
    print(
        f"{'camera':10} {'size':>10} {'valid':>8} {'ms':>7}  up at centre      latitude° at centre"
    )
    for name, cam in cameras.items():
        start = time.perf_counter()
        field = pf.perspective_field(cam)
        ms = (time.perf_counter() - start) * 1e3
        centre = pf.perspective_at(cam, np.array([cam.width / 2, cam.height / 2]))
        ux, uy = centre.up
        print(
            f"{name:10} {cam.width:>4}x{cam.height:<5} {field.valid.mean():8.1%} {ms:7.1f}  "
            f"({ux:+.4f}, {uy:+.4f})  {math.degrees(float(centre.latitude)):+8.3f}"
        )
        path = pf.save_field(out_dir / f"{name}.npz", field, camera=cam)
        again = pf.load_field(path)
        assert np.array_equal(again.valid, field.valid)
    print(f"fields saved to {out_dir}/")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out"))
