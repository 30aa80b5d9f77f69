"""``pfields dataset``: training pairs (view, exact Perspective Field) from panoramas.

For every panorama in a folder and every view index, a camera is drawn from the paper's
distribution with a seed made of ``(--seed, panorama name, view index)``; the view is
rendered (:func:`pfields.render`), its field computed (:func:`pfields.perspective_field`)
and both written with the camera. The output folder holds::

    images/<panorama>_<view>.png     the view (the panorama's bit depth)
    fields/<panorama>_<view>.npz     pfields.save_field(..., camera=camera)
    manifest.jsonl                   one JSON object per view, sorted by name
    dataset.json                     the run's settings (a resumed run must match them)

The per-view work is the pure function :func:`make_view`; the camera of a view comes from
the pure function :func:`view_camera`, so any scheduler (a process pool here, Dask or Ray
on a cluster) can map them and get the same files.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import dataclasses
import hashlib
import json
import math
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from .. import __version__
from ..cameras import Camera, camera_to_dict
from ..errors import PFieldsError
from ..fields import PerspectiveField, perspective_field
from ..io import read_image, save_field, write_image
from ..panorama import PRESETS, Interpolation, render, sample_cameras
from . import parse_size

__all__ = [
    "DatasetConfig",
    "Summary",
    "general_vfov",
    "make_view",
    "register",
    "run",
    "view_camera",
    "view_record",
]

#: Panorama file suffixes the command reads (case-insensitive).
SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
_TMP_PREFIX = ".pfields-tmp-"
_MANIFEST = "manifest.jsonl"
_SETTINGS = "dataset.json"


@dataclasses.dataclass(frozen=True)
class DatasetConfig:
    """Settings of a dataset run; everything that determines the output files.

    Parameters
    ----------
    views_per_panorama : int
        Views drawn from each panorama.
    width, height : int
        View size in pixels.
    model : {"pinhole", "unified", "equirectangular"}
        Camera model of the views.
    preset : {"training", "stanford2d3d", "tartanair"}
        Camera distribution (:data:`pfields.panorama.PRESETS`).
    seed : int
        Base seed; each view's camera depends on ``(seed, panorama name, view index)`` only.
    interpolation : {"nearest", "linear", "cubic"}
        Resampling kernel of the views.
    field_dtype : {"float32", "float64"}
        Float type of the saved fields.
    """

    views_per_panorama: int = 4
    width: int = 320
    height: int = 320
    model: str = "pinhole"
    preset: str = "training"
    seed: int = 0
    interpolation: Interpolation = "linear"
    field_dtype: str = "float32"


def view_camera(config: DatasetConfig, panorama_name: str, index: int) -> tuple[Camera, float]:
    """The camera and yaw of one view: a pure function of its arguments.

    Parameters
    ----------
    config : DatasetConfig
        Seed, model, preset and view size.
    panorama_name : str
        The panorama's file name without its suffix.
    index : int
        View index, ``0 ≤ index < views_per_panorama``.

    Returns
    -------
    camera : Camera
        Drawn with :func:`pfields.sample_cameras` from ``config.preset``.
    yaw : float
        Radians, uniform in ``[−π, π)``.

    Notes
    -----
    The random stream is ``numpy.random.default_rng(SeedSequence([seed, index, *h]))``
    with ``h`` the first 16 bytes of the SHA-256 of the name as four 32-bit words: the
    same view gets the same camera whichever worker renders it, and whichever other
    panoramas are in the folder.
    """
    digest = hashlib.sha256(panorama_name.encode("utf-8")).digest()
    words = [int.from_bytes(digest[k : k + 4], "little") for k in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, index, *words]))
    (camera,) = sample_cameras(
        1, rng, model=config.model, preset=config.preset, width=config.width, height=config.height
    )
    yaw = float(rng.uniform(-math.pi, math.pi))
    return camera, yaw


def make_view(
    panorama: NDArray[Any],
    camera: Camera,
    yaw: float,
    *,
    interpolation: Interpolation = "linear",
    field_dtype: str = "float32",
) -> tuple[NDArray[Any], PerspectiveField]:
    """One training pair: the view of ``panorama`` and its exact Perspective Field.

    Parameters
    ----------
    panorama : ndarray, shape (H, W) or (H, W, C)
        Equirectangular panorama (see :func:`pfields.render`).
    camera : Camera
        The view's camera.
    yaw : float
        Longitude of the optical axis, radians.
    interpolation : {"nearest", "linear", "cubic"}, optional
        Resampling kernel.
    field_dtype : {"float32", "float64"}, optional
        Float type of the field.

    Returns
    -------
    image : ndarray, shape (h, w) or (h, w, C)
        The view; pixels the camera cannot see hold 0 (NaN for float panoramas) and are
        invalid in the field too.
    field : PerspectiveField
        ``perspective_field(camera)``.
    """
    view = render(panorama, camera, yaw=yaw, interpolation=interpolation)
    return view.image, perspective_field(camera, dtype=np.dtype(field_dtype))


def general_vfov(camera: Camera) -> float:
    """FoV*: the angle (radians) between the rays through ``(W/2, 0)`` and ``(W/2, H)``."""
    rays, valid = camera.unproject(
        np.array([[camera.width / 2, 0.0], [camera.width / 2, float(camera.height)]])
    )
    if not valid.all():
        return math.nan
    a, b = rays[0], rays[1]
    return float(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


def view_record(
    config: DatasetConfig, panorama_file: str, index: int, camera: Camera, yaw: float
) -> dict[str, Any]:
    """The manifest entry of a view (radians in ``yaw`` and the camera; degrees in ``_deg``)."""
    stem = _view_stem(Path(panorama_file).stem, index)
    return {
        "name": stem,
        "image": f"images/{stem}.png",
        "field": f"fields/{stem}.npz",
        "panorama": panorama_file,
        "view": index,
        "yaw": yaw,
        "yaw_deg": math.degrees(yaw),
        "roll_deg": math.degrees(camera.roll),
        "pitch_deg": math.degrees(camera.pitch),
        "vfov_deg": math.degrees(general_vfov(camera)),
        "width": camera.width,
        "height": camera.height,
        "camera": camera_to_dict(camera),
    }


def _view_stem(panorama_name: str, index: int) -> str:
    return f"{panorama_name}_{index:04d}"


# -- atomic files ---------------------------------------------------------------------------


@contextlib.contextmanager
def _atomic_path(final: Path) -> Iterator[Path]:
    """A temporary path beside ``final`` (same suffix); moved onto ``final`` on success."""
    fd, name = tempfile.mkstemp(prefix=_TMP_PREFIX, suffix=final.suffix, dir=final.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _write_text(final: Path, text: str) -> None:
    with _atomic_path(final) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _write_view(
    out_dir: Path, record: dict[str, Any], image: NDArray[Any], field: PerspectiveField,
    camera: Camera,
) -> None:  # fmt: skip
    """Write the image, then the field (whose presence marks the view finished)."""
    with _atomic_path(out_dir / record["image"]) as tmp:
        write_image(tmp, image)
    meta = {"panorama": record["panorama"], "view": record["view"], "yaw": record["yaw"]}
    with _atomic_path(out_dir / record["field"]) as tmp:
        save_field(tmp, field, camera=camera, metadata=meta)


def _finished(out_dir: Path, record: dict[str, Any]) -> bool:
    image, field = str(record["image"]), str(record["field"])
    return (out_dir / image).is_file() and (out_dir / field).is_file()


# -- the work of one panorama (runs in a worker) ---------------------------------------------


def _render_panorama(
    path: str, indices: Sequence[int], config: DatasetConfig, out_dir: str
) -> tuple[str, int, str | None]:
    """Render and write the given views of one panorama; returns (file, views, error)."""
    name = Path(path).name
    try:
        panorama = read_image(path)
    except (PFieldsError, OSError):
        return name, 0, "not a readable image"
    h, w = panorama.shape[:2]
    if w != 2 * h:
        return name, 0, f"not a 2:1 equirectangular panorama (got {w}×{h} pixels)"
    if panorama.dtype not in (np.uint8, np.uint16):
        return name, 0, f"unsupported pixel type {panorama.dtype} (need 8 or 16 bits)"
    done = 0
    for index in indices:
        camera, yaw = view_camera(config, Path(path).stem, index)
        try:
            image, field = make_view(
                panorama,
                camera,
                yaw,
                interpolation=config.interpolation,
                field_dtype=config.field_dtype,
            )
        except PFieldsError as error:  # e.g. a panorama too large for OpenCV's remap
            return name, done, f"cannot render view {index} ({error})"
        record = view_record(config, name, index, camera, yaw)
        _write_view(Path(out_dir), record, image, field, camera)
        done += 1
    return name, done, None


def _worker_init() -> None:
    import cv2

    cv2.setNumThreads(1)  # one process per core; no nested threads


# -- progress ----------------------------------------------------------------------------------


class _Progress:
    def __init__(self, total: int, stream: TextIO, enabled: bool):
        self.total, self.done, self.stream, self.enabled = total, 0, stream, enabled
        self.start = time.perf_counter()

    def advance(self, views: int) -> None:
        before, self.done = self.done, self.done + views
        if not self.enabled:
            return
        tty = self.stream.isatty()
        if not tty and 10 * before // max(self.total, 1) == 10 * self.done // max(self.total, 1):
            return  # a log file gets a line per tenth, a terminal a redrawn bar
        width = 30
        filled = width * self.done // max(self.total, 1)
        rate = self.done / max(time.perf_counter() - self.start, 1e-9)
        start, end = ("\r", "") if tty else ("", "\n")
        self.stream.write(
            f"{start}[{'#' * filled}{'.' * (width - filled)}] "
            f"{self.done}/{self.total} views  {rate:.1f} views/s{end}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.stream.isatty():
            self.stream.write("\n")
            self.stream.flush()


# -- the run ------------------------------------------------------------------------------------


@dataclasses.dataclass
class Summary:
    """What a run did."""

    panoramas: int = 0
    written: int = 0
    skipped: int = 0
    failed: dict[str, str] = dataclasses.field(default_factory=dict)
    seconds: float = 0.0


def run(
    panorama_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    config: DatasetConfig,
    *,
    workers: int = 1,
    progress: bool = True,
    stream: TextIO | None = None,
) -> Summary:
    """Make (or complete) a dataset; see the module docstring for the layout.

    Parameters
    ----------
    panorama_dir : path
        Folder of panoramas (files with a suffix in :data:`SUFFIXES`, not recursive).
    out_dir : path
        Output folder, created if needed. Views already finished there are skipped; a
        folder made with other settings is refused.
    config : DatasetConfig
        The settings.
    workers : int, optional
        Processes; ``1`` works in this process, ``0`` uses every core.
    progress : bool, optional
        Draw a progress bar on ``stream``.
    stream : text file, optional
        Where reports go; default ``sys.stderr``.

    Returns
    -------
    Summary
        Counts, and the panoramas that failed with the reason.
    """
    out = stream or sys.stderr
    start = time.perf_counter()
    source, target = Path(panorama_dir), Path(out_dir)
    if not source.is_dir():
        raise PFieldsError(f"PANORAMA_DIR {source} is not a folder")
    (target / "images").mkdir(parents=True, exist_ok=True)
    (target / "fields").mkdir(parents=True, exist_ok=True)
    _check_settings(target, config)
    for stale in [*target.glob(f"*/{_TMP_PREFIX}*"), *target.glob(f"{_TMP_PREFIX}*")]:
        stale.unlink()  # left by an interrupted run; never under a final name

    summary = Summary()
    files = sorted(p for p in source.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES)
    records: list[dict[str, Any]] = []
    jobs: list[tuple[str, list[int]]] = []
    stems: dict[str, str] = {}
    for path in files:
        if path.stem in stems:
            summary.failed[path.name] = f"same name as {stems[path.stem]}"
            continue
        stems[path.stem] = path.name
        todo = []
        for index in range(config.views_per_panorama):
            camera, yaw = view_camera(config, path.stem, index)
            record = view_record(config, path.name, index, camera, yaw)
            records.append(record)
            if _finished(target, record):
                summary.skipped += 1
            else:
                todo.append(index)
        if todo:
            jobs.append((str(path), todo))
    summary.panoramas = len(files)

    bar = _Progress(sum(len(t) for _, t in jobs), out, progress)
    results = []
    if workers == 1 or len(jobs) <= 1:
        for path_str, todo in jobs:
            results.append(_render_panorama(path_str, todo, config, str(target)))
            bar.advance(len(todo))
    else:
        count = workers if workers > 0 else (os.cpu_count() or 1)
        # "spawn": fresh interpreters; forking a process whose OpenCV thread pool has run
        # can deadlock the children.
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(
            count, mp_context=context, initializer=_worker_init
        ) as pool:
            futures = {
                pool.submit(_render_panorama, p, t, config, str(target)): len(t) for p, t in jobs
            }
            for future in concurrent.futures.as_completed(futures):
                results.append(future.result())
                bar.advance(futures[future])
    bar.close()
    for name, views, error in results:
        summary.written += views
        if error is not None:
            summary.failed[name] = error
    failed_files = set(summary.failed)
    manifest = [r for r in records if r["panorama"] not in failed_files]
    manifest.sort(key=lambda r: r["name"])
    _write_text(target / _MANIFEST, "".join(json.dumps(r, sort_keys=True) + "\n" for r in manifest))
    summary.seconds = time.perf_counter() - start
    for name, reason in sorted(summary.failed.items()):
        out.write(f"pfields dataset: skipped {name}: {reason}\n")
    out.write(
        f"pfields dataset: {summary.panoramas - len(summary.failed)} of {summary.panoramas} "
        f"panoramas, {summary.written} views written, {summary.skipped} already done, "
        f"{len(summary.failed)} failed, {summary.seconds:.1f} s\n"
    )
    return summary


def _check_settings(target: Path, config: DatasetConfig) -> None:
    settings = {"pfields_version": __version__, **dataclasses.asdict(config)}
    path = target / _SETTINGS
    if path.exists():
        try:
            previous = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as error:
            raise PFieldsError(f"{path} is not valid JSON ({error})") from error
        changed = {k: (previous.get(k), v) for k, v in settings.items() if previous.get(k) != v}
        if changed:
            raise PFieldsError(
                f"{target} holds a dataset made with other settings {changed} "
                "(old, new); use another OUT_DIR or the same settings to resume"
            )
        return
    _write_text(path, json.dumps(settings, indent=2, sort_keys=True) + "\n")


# -- command line --------------------------------------------------------------------------------


def register(subparsers: Any) -> None:
    """Add the ``dataset`` sub-command."""
    parser = subparsers.add_parser(
        "dataset",
        help="training pairs (views and exact Perspective Fields) from panoramas",
        description=(
            "Render views of every 2:1 equirectangular panorama in PANORAMA_DIR with cameras "
            "drawn from the paper's distribution; write the images, field files and a "
            "manifest (manifest.jsonl) to OUT_DIR. Deterministic for a seed, resumable."
        ),
    )
    parser.add_argument("panorama_dir", metavar="PANORAMA_DIR", help="folder of panoramas")
    parser.add_argument("out_dir", metavar="OUT_DIR", help="output folder (resumed if present)")
    parser.add_argument("--views-per-panorama", type=int, default=4, metavar="N", help="default 4")
    parser.add_argument(
        "--size",
        type=parse_size,
        default=(320, 320),
        metavar="WxH",
        help="view size, default 320x320",
    )
    parser.add_argument(
        "--model", choices=("pinhole", "unified", "equirectangular"), help="default pinhole"
    )
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="training",
        help="camera distribution, default training (roll ±45°, pitch ±90°, vfov 30–120°)",
    )
    parser.add_argument("--seed", type=int, default=0, help="default 0")
    parser.add_argument("--workers", type=int, default=1, help="processes (0: every core)")
    parser.add_argument(
        "--interpolation", choices=("nearest", "linear", "cubic"), help="default linear"
    )
    parser.add_argument(
        "--field-dtype", choices=("float32", "float64"), default="float32", help="default float32"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=_main, model="pinhole", interpolation="linear")


def _main(args: argparse.Namespace) -> int:
    if args.views_per_panorama < 1:
        sys.stderr.write("pfields dataset: --views-per-panorama must be ≥ 1\n")
        return 2
    if args.seed < 0 or args.workers < 0:
        sys.stderr.write("pfields dataset: --seed and --workers must be ≥ 0\n")
        return 2
    config = DatasetConfig(
        views_per_panorama=args.views_per_panorama,
        width=args.size[0],
        height=args.size[1],
        model=args.model,
        preset=args.preset,
        seed=args.seed,
        interpolation=args.interpolation,
        field_dtype=args.field_dtype,
    )
    try:
        summary = run(
            args.panorama_dir, args.out_dir, config, workers=args.workers, progress=not args.quiet
        )
    except PFieldsError as error:
        sys.stderr.write(f"pfields dataset: {error}\n")
        return 2
    return 1 if summary.failed else 0
