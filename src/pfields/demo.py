"""The demo: views of the built-in panorama, their fields, and the cameras recovered.

``pfields demo [--out DIR]`` (or ``python -m pfields demo``) runs ``run_demo``:
it renders views with several camera models from
[`pfields.synthetic_panorama`][pfields.synthetic_panorama],
computes their exact Perspective Fields, perturbs them the way a network's prediction
would be wrong (smooth noise and outliers), recovers each camera with
[`pfields.calibrate`][pfields.calibrate], writes a contact sheet and prints true vs recovered
parameters. Two of the views are distorted photos — a Brown–Conrady wide-angle and a
Kannala–Brandt fisheye —, which the recovered camera undistorts
([`pfields.undistorted`][pfields.undistorted]) and straightens
([`pfields.upright`][pfields.upright]) in the contact sheet.

Rendering and pictures need OpenCV; without it (a plain ``pip install pfields``) the demo
computes the fields and recovers the cameras from them, and says in one line that the
pictures need ``pfields[opencv]``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ._checks import check_image_size, check_path, check_rng
from .calibration import calibrate, perturb_field
from .cameras import (
    BrownConrady,
    Camera,
    Equirectangular,
    IntrinsicCamera,
    KannalaBrandt,
    Pinhole,
    UnifiedSpherical,
    general_vfov,
    principal_point,
)
from .errors import InvalidTypeError, MissingDependencyError
from .fields import perspective_field
from .panorama import synthetic_panorama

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
        (
            "wide-angle (Brown-Conrady)",
            BrownConrady.from_fov(
                width, height, deg(100), k1=-0.3, k2=0.08, roll=deg(-14), pitch=deg(22)
            ),
            1.2,
        ),
        (
            "fisheye (Kannala-Brandt)",
            KannalaBrandt.from_fov(width, height, deg(150), k1=0.05, roll=deg(10), pitch=deg(-25)),
            -2.4,
        ),
    ]


#: Pixels on each fit's residual grid: a quarter of calibrate's default, so that the six
#: fits (two with lens distortion, each from several starts) take about a second in all.
FIT_PIXELS = 1024

#: The models whose views the demo undistorts and straightens with the recovered camera.
LENS_MODELS: tuple[str, ...] = (BrownConrady.model, KannalaBrandt.model)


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
        One per camera of [`demo_cameras`][pfields.demo.demo_cameras]. Without OpenCV the
        fields and recovered cameras are the same and ``render_ms`` is NaN: no picture is
        written, and one line of ``report`` names ``pfields[opencv]``.
    """
    import scipy.optimize  # noqa: F401  (imported once here, so timings exclude it)

    out = check_path("out_dir", out_dir)
    rng = check_rng("seed", seed)
    if not callable(report):
        raise InvalidTypeError(f"report must be callable; got {type(report).__name__}")
    cameras = demo_cameras(width, height)
    out.mkdir(parents=True, exist_ok=True)
    pano = synthetic_panorama(2048, 1024, seed=seed)
    pictures = _Pictures.start(out, pano)
    rows: list[DemoRow] = []
    for name, cam, yaw in cameras:
        start = time.perf_counter()
        view = pictures.render(cam, yaw)
        render_ms = _ms_since(start) if pictures.enabled else math.nan
        start = time.perf_counter()
        field = perspective_field(cam)
        field_ms = _ms_since(start)
        noisy = perturb_field(field, rng)
        start = time.perf_counter()
        result = calibrate(noisy, cam.model, max_pixels=FIT_PIXELS)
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
        pictures.add(name, view, field, result.camera if cam.model in LENS_MODELS else None)
    for line in _table(rows):
        report(line)
    report(pictures.finish())
    return rows


class _Pictures:
    """The contact sheet's tiles, or nothing without OpenCV (which renders and draws)."""

    def __init__(self, out: Path, pano: Any, viz: Any, panorama: Any):
        self.out, self.pano, self.viz, self.panorama = out, pano, viz, panorama
        self.enabled = viz is not None
        self.tiles: list[Any] = []
        self.labels: list[str] = []

    @classmethod
    def start(cls, out: Path, pano: Any) -> _Pictures:
        """Write ``panorama.png``; without OpenCV, a collector that collects nothing."""
        try:
            from . import panorama, viz
        except MissingDependencyError:
            return cls(out, pano, None, None)
        viz.save_png(out / "panorama.png", pano[::4, ::4])
        return cls(out, pano, viz, panorama)

    def render(self, cam: Camera, yaw: float) -> Any:
        """The camera's view of the panorama (None without OpenCV)."""
        return self.panorama.render(self.pano, cam, yaw=yaw).image if self.enabled else None

    def add(self, name: str, view: Any, field: Any, lens: Camera | None) -> None:
        """The view and its field; for a lens, also undistorted and upright with ``lens``."""
        if not self.enabled:
            return
        self.tiles += [view, self.viz.draw_field(view, field)]
        self.labels += [name, "its Perspective Field"]
        if isinstance(lens, IntrinsicCamera):  # the recovered camera (None if the fit failed)
            flat = self.panorama.undistorted(lens)
            for target, label in (
                (flat, "undistorted (recovered camera)"),
                (self.panorama.upright(flat), "undistorted and upright"),
            ):
                maps = self.panorama.reproject_maps(lens, target)
                self.tiles.append(maps.apply(view).image)
                self.labels.append(label)

    def finish(self) -> str:
        """Write the contact sheet; the line that says what was written (or skipped)."""
        if not self.enabled:
            return (
                "pictures skipped: rendering and drawing need OpenCV, "
                'pip install "pfields[opencv]" (the fields and cameras above need none)'
            )
        sheet = self.viz.contact_sheet(self.tiles, columns=4, labels=self.labels)
        legend = self.viz.latitude_legend(max(min(sheet.shape[0] - 8, 360), 60))
        self.viz.save_png(self.out / "demo.png", self.viz.with_legend(sheet, legend))
        return f"wrote {self.out / 'demo.png'} and {self.out / 'panorama.png'}"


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
        f"{'camera':28} {'':11} {'roll°':>8} {'pitch°':>8} {'FoV*°':>8} {'cx':>8} {'cy':>8}"
        f" {'render ms':>10} {'field ms':>9} {'calib ms':>9}  lens",
    ]
    for row in rows:
        t = _describe(row.true)
        lines.append(
            f"{row.name:28} {'true':11} "
            + " ".join(f"{v:8.2f}" for v in t)
            + (f" {'—':>10}" if math.isnan(row.render_ms) else f" {row.render_ms:10.1f}")
            + f" {row.field_ms:9.1f} {row.calibrate_ms:9.1f}"
            + _lens(row.true)
        )
        if row.recovered is None:
            lines.append(f"{'':28} {'failed':11}")
            continue
        r = _describe(row.recovered)
        status = "recovered" if row.success else "unconverged"
        lens = _lens(row.recovered)
        numbers = " ".join(f"{v:8.2f}" for v in r)
        lines.append(f"{'':28} {status:11} {numbers}" + (" " * 32 + lens if lens else ""))
    return lines


def _lens(cam: Camera) -> str:
    """The parameters calibration estimates of ``cam``'s own ones (``xi``, ``k1``, ...)."""
    if not isinstance(cam, IntrinsicCamera):
        return ""
    own = [f"{p.name} {getattr(cam, p.name):.3f}" for p in cam.parameters if p.estimated]
    return ("  " + ", ".join(own)) if own else ""
