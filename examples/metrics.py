"""Metrics and interop: score predicted fields the paper's way, convert other tools' cameras.

Run: ``python examples/metrics.py [OUT_DIR]`` (a second or two; no downloads). Writes
``metrics_errors.png`` (default into ``docs/gallery``): the per-pixel up error, latitude
error and PFD of a predicted camera against the truth, labelled, on one error scale.
"""

import math
import sys
from pathlib import Path

import numpy as np

import pfields as pf
from pfields.interop import geocalib, opencv, perspective2d, py360convert

GALLERY = Path(__file__).resolve().parent.parent / "docs" / "gallery"


def noisy(field: pf.PerspectiveField, rng: np.random.Generator, deg: float) -> pf.PerspectiveField:
    """A field with Gaussian noise of ``deg`` degrees on every up angle and latitude."""
    a = rng.normal(0.0, math.radians(deg), field.shape)
    c, s = np.cos(a), np.sin(a)
    ux, uy = field.up[..., 0], field.up[..., 1]
    up = np.stack([c * ux - s * uy, s * ux + c * uy], axis=-1)
    lat = np.clip(field.latitude + rng.normal(0.0, math.radians(deg), field.shape), -1.5, 1.5)
    return pf.PerspectiveField(up, lat)


def main(out_dir: Path = GALLERY) -> None:
    rng = np.random.default_rng(0)

    # 1. One image: a prediction off by a few degrees.
    truth = pf.Pinhole.from_degrees(320, 240, vfov_deg=60, roll_deg=4, pitch_deg=12)
    guess = pf.Pinhole.from_degrees(320, 240, vfov_deg=66, roll_deg=1, pitch_deg=9, cx=170.0)
    gt, pred = pf.perspective_field(truth), pf.perspective_field(guess)
    print(f"APFD (λ = 0.5): {math.degrees(pf.apfd(pred, gt)):.3f}°")
    e = pf.field_errors(pred, gt)
    print(
        f"up: mean {e.up_mean_deg:.3f}°, median {e.up_median_deg:.3f}°, "
        f"< 5°: {100 * e.up_within:.1f}%  |  latitude: mean {e.latitude_mean_deg:.3f}°, "
        f"median {e.latitude_median_deg:.3f}°, < 5°: {100 * e.latitude_within:.1f}%"
    )
    c = pf.camera_errors(guess, truth)
    print(
        f"camera: |Δroll| {c.roll_deg:.2f}°, |Δpitch| {c.pitch_deg:.2f}°, "
        f"|ΔFoV*| {c.general_vfov_deg:.2f}°, |Δcx|/W {c.rel_cx:.4f}, |Δcy|/H {c.rel_cy:.4f}"
    )
    print(f"FoV* of the guess: {math.degrees(pf.general_vfov(guess)):.3f}° (vfov 66°, shifted cx)")

    up_deg = np.degrees(pf.up_error(pred, gt))
    lat_deg = np.degrees(pf.latitude_error(pred, gt))
    pfd_deg = np.degrees(pf.pfd(pred, gt))
    top = float(max(np.nanmax(up_deg), np.nanmax(lat_deg)))
    sheet = pf.viz.contact_sheet(
        [pf.viz.error_colormap(e, top) for e in (up_deg, lat_deg, pfd_deg)],
        columns=3,
        labels=["up error", "latitude error", "PFD (lambda = 0.5)"],
    )
    legend = pf.viz.error_legend(sheet.shape[0] - 8, top, title="error (deg)")
    out = pf.viz.save_png(out_dir / "metrics_errors.png", pf.viz.with_legend(sheet, legend))
    print(f"wrote {out} (up | latitude | PFD, 0–{top:.1f}°)")

    # 2. A data set: the paper's protocol vs pooling every pixel.
    errors = []
    for i, (w, h) in enumerate([(64, 48), (64, 48), (320, 240), (32, 24), (160, 120)]):
        cam = pf.Pinhole.from_degrees(w, h, vfov_deg=50 + 10 * i, pitch_deg=-10 + 5 * i)
        field = pf.perspective_field(cam)
        errors.append(pf.field_errors(noisy(field, rng, 1.0 + 2.0 * i), field))
    print(f"\n{'protocol':10} {'up mean':>8} {'up med':>8} {'up <5°':>7} {'lat mean':>9}")
    for protocol in ("paper", "pooled", "evaluator"):
        s = pf.aggregate(errors, protocol=protocol)
        print(
            f"{protocol:10} {s.up_mean_deg:8.3f} {s.up_median_deg:8.3f} "
            f"{100 * s.up_within:6.1f}% {s.latitude_mean_deg:9.3f}"
        )

    # 3. Other tools' cameras.
    cam = perspective2d.camera_from_params(
        width=640, height=480, roll_deg=3, pitch_deg=-8, general_vfov_deg=58, rel_cx=0.04
    )
    print(f"\nperspective2d → {perspective2d.params_from_camera(cam)}")
    print("their latitude grid vs pixel centres (max |Δ latitude|, vfov 60°):")
    for size in (32, 64, 320):
        c = perspective2d.camera_from_params(
            width=size, height=size, roll_deg=0, pitch_deg=0, vfov_deg=60
        )
        theirs = perspective2d.ground_truth_field(c).latitude
        ours = pf.perspective_field(c).latitude
        print(f"  {size:4d} × {size:<4d} {np.degrees(np.abs(theirs - ours)).max():.3f}°")
    view, yaw = py360convert.camera_from_e2p(
        fov_deg=(90, 70), u_deg=45, v_deg=10, out_hw=(480, 640), in_rot_deg=5
    )
    print(f"py360convert e2p → fx {view.fx:.3f}, fy {view.fy:.3f}, yaw {math.degrees(yaw):g}°")
    print(f"  and back: {py360convert.e2p_from_camera(view, yaw)}")
    print(f"GeoCalib vector: {geocalib.vector_from_camera(view).round(3).tolist()}")
    print(f"OpenCV K:\n{opencv.matrix_from_camera(view).round(3)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else GALLERY)
