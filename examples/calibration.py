"""Calibration: camera parameters back from a (noisy) Perspective Field.

Makes the field of a cropped camera, spoils it with the benchmark's noise protocol
(smooth 2° noise and 5% outliers), calibrates it three ways and prints the errors, then
draws the noisy field beside the fitted camera's, with the true and fitted horizons.

Run: ``python examples/calibration.py [OUT_DIR]`` (writes ``calibration.png``;
default ``docs/gallery``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import pfields as pf
from pfields.calibration import perturb_field
from pfields.cameras import centered_vfov


def describe(cam: pf.Camera) -> str:
    return (
        f"roll {math.degrees(cam.roll):7.2f}°  pitch {math.degrees(cam.pitch):7.2f}°  "
        f"vfov {math.degrees(centered_vfov(cam)):6.2f}°  "
        f"cx {cam.cx:7.2f}  cy {cam.cy:7.2f}"  # type: ignore[attr-defined]
    )


def draw(field: pf.PerspectiveField, truth: pf.Camera, fitted: pf.Camera) -> np.ndarray:
    """The noisy field and the fitted camera's field, with the true (gold) and fitted
    (red) horizons on both."""
    tiles = []
    for shown in (field, pf.perspective_field(fitted)):
        picture = pf.viz.draw_field(None, shown)
        picture = pf.viz.draw_horizon(picture, truth)
        tiles.append(pf.viz.draw_horizon(picture, fitted, color=(220, 30, 30), thickness=1))
    sheet = pf.viz.contact_sheet(
        tiles,
        columns=2,
        labels=[
            "noisy field (2° smooth noise, 5% outliers)",
            "the fitted camera's exact field",
        ],
    )
    return pf.viz.with_legend(sheet, pf.viz.latitude_legend(sheet.shape[0] - 8))


def main(out_dir: Path) -> None:
    # a 640×480 camera, cropped to its upper-right 320×240: the principal point is far
    # from the crop's centre
    full = pf.Pinhole.from_degrees(640, 480, vfov_deg=70, roll_deg=12, pitch_deg=25)
    x0, y0 = 300, 20
    truth = pf.Pinhole(
        320, 240, full.fx, full.fy, full.cx - x0, full.cy - y0, full.roll, full.pitch
    )
    clean = pf.perspective_field(full)[y0 : y0 + 240, x0 : x0 + 320]
    noisy = perturb_field(clean, np.random.default_rng(0))

    print(f"truth               {describe(truth)}")
    for name, field, kwargs in (
        ("clean, default", clean, {}),
        ("noisy, default", noisy, {}),
        ("noisy, centred", noisy, {"estimate_principal_point": False}),
        ("noisy, linear", noisy, {"loss": "linear"}),
    ):
        res = pf.calibrate(field, **kwargs)  # type: ignore[arg-type]
        assert res.camera is not None
        print(f"{name:19} {describe(res.camera)}  ({1000 * res.elapsed:.0f} ms)")
        if name == "noisy, default":
            fitted = res.camera
            se = res.stderr
            print(
                f"{'':19} ± roll {math.degrees(se['roll']):.2f}°, pitch "
                f"{math.degrees(se['pitch']):.2f}°, vfov {math.degrees(se['vfov']):.2f}°, "
                f"cx {se['cx']:.1f}, cy {se['cy']:.1f} px (white-residual standard errors)"
            )
    out = pf.viz.save_png(out_dir / "calibration.png", draw(noisy, truth, fitted))
    print(f"wrote {out}")


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else root / "docs" / "gallery")
