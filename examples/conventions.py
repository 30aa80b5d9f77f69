"""One picture per row of the conventions table: pitch, roll, principal point, field of view.

Each picture is a view of the built-in synthetic panorama with its Perspective Field drawn
on it (green up arrows, latitude colours and 10° contours, the horizon in bold), labelled,
with the latitude colour bar.

Run: ``python examples/conventions.py [OUT_DIR]`` (default ``docs/gallery``).
"""

import sys
from pathlib import Path

import pfields as pf

WIDTH, HEIGHT = 240, 180


def view(pano, cam, yaw=0.3):
    image = pf.render(pano, cam, yaw=yaw).image
    return pf.viz.draw_field(image, pf.perspective_field(cam), spacing=20)


def row(pano, cams, labels, out):
    sheet = pf.viz.contact_sheet([view(pano, c) for c in cams], columns=len(cams), labels=labels)
    legend = pf.viz.latitude_legend(sheet.shape[0] - 8)
    return pf.viz.save_png(out, pf.viz.with_legend(sheet, legend))


def main(out_dir: Path) -> None:
    pano = pf.synthetic_panorama(2048, 1024, seed=0)
    base = {"vfov_deg": 70}
    pitches = (-30, 0, 30)
    rolls = (-20, 0, 20)
    written = [
        row(
            pano,
            [pf.Pinhole.from_degrees(WIDTH, HEIGHT, pitch_deg=p, **base) for p in pitches],
            [f"pitch {p:+d} deg (> 0 looks up)" for p in pitches],
            out_dir / "conventions_pitch.png",
        ),
        row(
            pano,
            [
                pf.Pinhole.from_degrees(WIDTH, HEIGHT, roll_deg=r, pitch_deg=10, **base)
                for r in rolls
            ],
            [f"roll {r:+d} deg (> 0 tilts up left)" for r in rolls],
            out_dir / "conventions_roll.png",
        ),
        row(
            pano,
            [
                pf.Pinhole.from_degrees(WIDTH, HEIGHT, pitch_deg=20, **base),
                pf.Pinhole.from_degrees(WIDTH, HEIGHT, pitch_deg=20, cx=WIDTH * 0.8, **base),
                pf.Pinhole.from_degrees(WIDTH, HEIGHT, pitch_deg=20, cy=HEIGHT * 0.8, **base),
            ],
            ["centred (W/2, H/2)", "cx = 0.8 W", "cy = 0.8 H"],
            out_dir / "conventions_principal_point.png",
        ),
        row(
            pano,
            [
                pf.Pinhole.from_degrees(WIDTH, HEIGHT, vfov_deg=v, pitch_deg=25)
                for v in (40, 70, 110)
            ],
            [f"vfov {v} deg, pitch +25" for v in (40, 70, 110)],
            out_dir / "conventions_vfov.png",
        ),
    ]
    for path in written:
        print(path)


if __name__ == "__main__":
    default = Path(__file__).resolve().parent.parent / "docs" / "gallery"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
