"""Running a dataset job: every view of every panorama, resumable, on several processes."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import multiprocessing
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from .._checks import check_path
from .._opencv import opencv
from ..cameras import Camera
from ..errors import InvalidTypeError, PFieldsError
from ..fields import PerspectiveField
from ..io import read_image, save_field, write_image
from .config import DatasetConfig, check_settings
from .files import atomic_path, remove_stale, write_text
from .views import make_view, view_camera, view_record

__all__ = ["MANIFEST", "SUFFIXES", "Summary", "run"]

#: Panorama file suffixes the job reads (case-insensitive).
SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
#: The manifest file in the output folder.
MANIFEST = "manifest.jsonl"


def _write_view(
    out_dir: Path, record: dict[str, Any], image: NDArray[Any], field: PerspectiveField,
    camera: Camera,
) -> None:  # fmt: skip
    """Write the image, then the field (whose presence marks the view finished)."""
    with atomic_path(out_dir / record["image"]) as tmp:
        write_image(tmp, image)
    meta = {"panorama": record["panorama"], "view": record["view"], "yaw": record["yaw"]}
    with atomic_path(out_dir / record["field"]) as tmp:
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
    cv2 = opencv()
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
    """What a run did: panoramas seen, views written and already done, failures, seconds."""

    panoramas: int = 0
    written: int = 0
    skipped: int = 0
    failed: dict[str, str] = dataclasses.field(default_factory=dict)
    seconds: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """Every attribute as plain Python values."""
        return dataclasses.asdict(self)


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
        Folder of panoramas (files with a suffix in ``SUFFIXES``, not recursive).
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
    source, target = check_path("panorama_dir", panorama_dir), check_path("out_dir", out_dir)
    if not isinstance(config, DatasetConfig):
        raise InvalidTypeError(f"config must be a DatasetConfig; got {type(config).__name__}")
    if not source.is_dir():
        raise PFieldsError(f"PANORAMA_DIR {source} is not a folder")
    (target / "images").mkdir(parents=True, exist_ok=True)
    (target / "fields").mkdir(parents=True, exist_ok=True)
    check_settings(target, config)
    remove_stale(target)  # left by an interrupted run; never under a final name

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
    write_text(target / MANIFEST, "".join(json.dumps(r, sort_keys=True) + "\n" for r in manifest))
    summary.seconds = time.perf_counter() - start
    for name, reason in sorted(summary.failed.items()):
        out.write(f"pfields dataset: skipped {name}: {reason}\n")
    out.write(
        f"pfields dataset: {summary.panoramas - len(summary.failed)} of {summary.panoramas} "
        f"panoramas, {summary.written} views written, {summary.skipped} already done, "
        f"{len(summary.failed)} failed, {summary.seconds:.1f} s\n"
    )
    return summary
