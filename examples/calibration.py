"""Calibration: camera parameters back from a (noisy) Perspective Field.

Makes the field of a cropped camera, spoils it with the benchmark's noise protocol
(smooth 2° noise and 5% outliers), calibrates it three ways and prints the errors, then
draws the noisy up vectors (white) and the fitted camera's (red) over its latitude map.

Run: ``python examples/calibration.py`` (writes ``docs/gallery/calibration.png``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

import pfields as pf
from pfields.calibrate import centred_vfov, perturb_field


def describe(cam: pf.Camera) -> str:
    return (
        f"roll {math.degrees(cam.roll):7.2f}°  pitch {math.degrees(cam.pitch):7.2f}°  "
        f"vfov {math.degrees(centred_vfov(cam)):6.2f}°  "
        f"cx {cam.cx:7.2f}  cy {cam.cy:7.2f}"  # type: ignore[attr-defined]
    )


def draw(
    field: pf.PerspectiveField, fitted: pf.Camera, step: int = 20, zoom: int = 2
) -> np.ndarray:
    """Latitude as colour, the fitted camera's up vectors in red, the noisy ones in white."""
    lat = np.nan_to_num(field.latitude, nan=0.0)
    gray = np.clip((lat / math.pi + 0.5) * 255, 0, 255).astype(np.uint8)
    gray = cv2.resize(gray, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST)
    image = cv2.applyColorMap(gray, cv2.COLORMAP_TWILIGHT_SHIFTED)
    model = pf.perspective_field(fitted)
    h, w = field.shape
    length = 0.45 * step * zoom
    for up_field, colour, width in ((model.up, (0, 0, 255), 3), (field.up, (255, 255, 255), 1)):
        for i in range(step // 2, h, step):
            for j in range(step // 2, w, step):
                up = up_field[i, j]
                if np.isfinite(up).all():
                    x, y = (j + 0.5) * zoom, (i + 0.5) * zoom
                    tip = (round(x + length * up[0]), round(y + length * up[1]))
                    cv2.arrowedLine(
                        image, (round(x), round(y)), tip, colour, width, cv2.LINE_AA, 0, 0.3
                    )
    return image


def main(out: Path) -> None:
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
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), draw(noisy, fitted))
    print(f"wrote {out}")


if __name__ == "__main__":
    root = Path(__file__).resolve().parent.parent
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else root / "docs" / "gallery" / "calibration.png")
