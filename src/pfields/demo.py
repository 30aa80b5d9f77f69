"""The demo: views of the built-in panorama, their fields, and the cameras recovered.

``pfields demo [--out DIR]`` (or ``python -m pfields demo``) runs ``run_demo``:
it renders views with several camera models from
[`pfields.synthetic_panorama`][pfields.synthetic_panorama],
computes their exact Perspective Fields, perturbs them the way a network's prediction
would be wrong (smooth noise and outliers), recovers each camera with
[`pfields.calibrate`][pfields.calibrate], writes a contact sheet and prints true vs recovered
parameters.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path

from ._checks import check_image_size, check_path, check_rng
from .calibration import calibrate, perturb_field
from .cameras import (
    Camera,
    Equirectangular,
    Pinhole,
    UnifiedSpherical,
    general_vfov,
    principal_point,
)
from .errors import InvalidTypeError
from .fields import perspective_field
from .panorama import render, synthetic_panorama
from .viz import contact_sheet, draw_field, latitude_legend, save_png, with_legend

__all__ = ["DemoRow", "demo_cameras", "run_demo"]


@dataclasses.dataclass(frozen=True)
class DemoRow:
    """One camera of the demo: what it was, what was recovered, and how long it took."""

    name: str
    model: str
    true: Camera
    recovered: Camera | None
    success: bool
    render_ms: float
    field_ms: float
    calibrate_ms: float


def demo_cameras(width: int, height: int) -> list[tuple[str, Camera, float]]:
    """The demo's cameras: ``(name, camera, yaw in radians)``; each is fitted with its own model."""
    width, height = check_image_size(width, height)
    deg = math.radians
    return [
        (
            "pinhole, shifted centre",
            Pinhole.from_fov(
                width,
                height,
                deg(60),
                roll=deg(12),
                pitch=deg(18),
                cx=0.42 * width,
                cy=0.56 * height,
            ),
            0.6,
        ),
        (
            "wide pinhole, looking down",
            Pinhole.from_fov(width, height, deg(100), roll=deg(-25), pitch=deg(-40)),
            2.2,
        ),
        (
            "fisheye (unified, xi 0.9)",
            UnifiedSpherical.from_fov(width, height, deg(150), xi=0.9, roll=deg(8), pitch=deg(30)),
            -1.3,
        ),
        (
            "equirectangular crop",
            Equirectangular(
                width,
                height,
                height / deg(90),
                height / deg(90),
                width / 2,
                height / 2,
                roll=deg(-10),
                pitch=deg(20),
            ),
            3.0,
        ),
    ]


def _ms_since(start: float) -> float:
    return (time.perf_counter() - start) * 1e3


def run_demo(
    out_dir: str | Path = "pfields-demo",
    *,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
    report: Callable[[str], None] = print,
) -> list[DemoRow]:
    """Run the demo and write ``demo.png`` (and ``panorama.png``) into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder, created if needed.
    width, height : int
        Size of each view in pixels.
    seed : int
        Seed of the synthetic panorama and of the field noise.
    report : callable
        Receives each line of the printed table.

    Returns
    -------
    list of DemoRow
    """
    import scipy.optimize  # noqa: F401  (imported once here, so timings exclude it)

    out = check_path("out_dir", out_dir)
    rng = check_rng("seed", seed)
    if not callable(report):
        raise InvalidTypeError(f"report must be callable; got {type(report).__name__}")
    cameras = demo_cameras(width, height)
    out.mkdir(parents=True, exist_ok=True)
    pano = synthetic_panorama(2048, 1024, seed=seed)
    save_png(out / "panorama.png", pano[::4, ::4])
    rows: list[DemoRow] = []
    tiles, labels = [], []
    for name, cam, yaw in cameras:
        start = time.perf_counter()
        view = render(pano, cam, yaw=yaw)
        render_ms = _ms_since(start)
        start = time.perf_counter()
        field = perspective_field(cam)
        field_ms = _ms_since(start)
        noisy = perturb_field(field, rng)
        start = time.perf_counter()
        result = calibrate(noisy, cam.model)
        calibrate_ms = _ms_since(start)
        rows.append(
            DemoRow(
                name,
                cam.model,
                cam,
                result.camera,
                result.success,
                render_ms,
                field_ms,
                calibrate_ms,
            )
        )
        image = view.image
        tiles += [image, draw_field(image, field)]
        labels += [name, "its Perspective Field"]
    sheet = contact_sheet(tiles, columns=4, labels=labels)
    legend = latitude_legend(max(min(sheet.shape[0] - 8, 360), 60))
    save_png(out / "demo.png", with_legend(sheet, legend))
    for line in _table(rows):
        report(line)
    report(f"wrote {out / 'demo.png'} and {out / 'panorama.png'}")
    return rows


def _describe(cam: Camera) -> tuple[float, float, float, float, float]:
    cx, cy = principal_point(cam)
    return (
        math.degrees(cam.roll),
        math.degrees(cam.pitch),
        math.degrees(general_vfov(cam)),
        cx,
        cy,
    )


def _table(rows: list[DemoRow]) -> list[str]:
    lines = [
        "Cameras recovered from noisy fields (2° smooth noise, 5% outliers):",
        f"{'camera':28} {'':9} {'roll°':>8} {'pitch°':>8} {'FoV*°':>8} {'cx':>8} {'cy':>8}"
        f" {'render ms':>10} {'field ms':>9} {'calib ms':>9}",
    ]
    for row in rows:
        t = _describe(row.true)
        lines.append(
            f"{row.name:28} {'true':9} "
            + " ".join(f"{v:8.2f}" for v in t)
            + f" {row.render_ms:10.1f} {row.field_ms:9.1f} {row.calibrate_ms:9.1f}"
        )
        if row.recovered is None:
            lines.append(f"{'':28} {'failed':9}")
            continue
        r = _describe(row.recovered)
        status = "recovered" if row.success else "unconverged"
        lines.append(f"{'':28} {status:9} " + " ".join(f"{v:8.2f}" for v in r))
    return lines
