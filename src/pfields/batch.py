"""Work over many files: the cameras of field files, on several processes, or of images.

The engine of ``pfields calibrate FILE...``:
[`expand_paths`][pfields.batch.expand_paths] turns files, folders and glob patterns into
field (or image) files, and [`calibrate_files`][pfields.batch.calibrate_files] yields one
[`FileCalibration`][pfields.batch.FileCalibration] per file, **in input order, as soon as
it is done**, so that a consumer can stream them (memory stays that of one field per
worker). [`calibrate_images`][pfields.batch.calibrate_images] does the same for images
through a network (``--checkpoint``). A file that cannot be read or fitted is reported by
name, never fatal.

Worker processes are fresh interpreters (``spawn``) that ignore Ctrl-C (the parent stops
them), exit when their parent dies (they watch its process id) and are terminated when
the consumer stops early.
"""

from __future__ import annotations

import errno
import glob
import multiprocessing
import os
import signal
import threading
import time
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._checks import as_list, check_path
from .errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from .interop.files import FIELD_SUFFIXES, load_any_field

__all__ = ["FileCalibration", "calibrate_files", "calibrate_images", "expand_paths"]


@dataclass(frozen=True)
class FileCalibration:
    """The calibration of one file: the report, or why there is none.

    Attributes
    ----------
    path : str
        The file, as given.
    report : dict or None
        [`pfields.calibration.report.report`][pfields.calibration.report.report] of the fit
        (``success`` may be ``False``), ``None`` when the file could not be read or fitted.
    error : str or None
        Why there is no report.
    """

    path: str
    report: dict[str, Any] | None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """Whether the file was read and the fit succeeded."""
        return self.report is not None and bool(self.report["success"])

    def as_dict(self) -> dict[str, Any]:
        """``{"file": path, **report}``, or ``{"file": path, "error": reason}``."""
        if self.report is None:
            return {"file": self.path, "error": self.error}
        return {"file": self.path, **self.report}


def expand_paths(
    items: Sequence[str | os.PathLike[str]], suffixes: Sequence[str] = FIELD_SUFFIXES
) -> tuple[list[Path], dict[str, str]]:
    """Files from files, folders and glob patterns, in the order given.

    A folder gives its files with one of ``suffixes`` (any case; default
    ``pfields.interop.files.FIELD_SUFFIXES``, the field files; sorted, not recursive); a
    pattern (``*``, ``?``, ``[``) that names no existing file gives its matches (sorted; for
    shells that do not expand them). A file is listed once.

    Returns
    -------
    paths : list of Path
        The files.
    problems : dict
        Items that gave nothing, with the reason.
    """
    wanted: set[str] = set()
    for k, suffix in enumerate(as_list("suffixes", suffixes)):
        if not isinstance(suffix, str):
            raise InvalidTypeError(
                f"suffixes[{k}] must be a suffix such as '.npz'; got {type(suffix).__name__}"
            )
        wanted.add(suffix.lower())
    paths: list[Path] = []
    problems: dict[str, str] = {}
    seen: set[Path] = set()

    def add(path: Path) -> None:
        if path not in seen:
            seen.add(path)
            paths.append(path)

    for k, item in enumerate(as_list("items", items)):
        path = check_path(f"items[{k}]", item)
        text = os.fspath(item)
        if path.is_dir():
            found = sorted(p for p in path.iterdir() if p.suffix.lower() in wanted and p.is_file())
            if not found:
                problems[text] = f"no {', '.join(suffixes)} files in this folder"
            for p in found:
                add(p)
        elif not path.exists() and glob.has_magic(text):
            matches = sorted(Path(m) for m in glob.glob(text) if Path(m).is_file())
            if not matches:
                problems[text] = "no file matches this pattern"
            for p in matches:
                add(p)
        else:
            add(path)  # a missing file is reported by calibrate_files, in its place
    return paths, problems


def calibrate_files(
    paths: Sequence[str | os.PathLike[str]],
    *,
    workers: int = 1,
    **options: Any,
) -> Iterator[FileCalibration]:
    """Calibrate every field file; yields one result per file, in order, as each is done.

    Parameters
    ----------
    paths : sequence of path
        Field files ([`pfields.interop.files.load_any_field`][pfields.interop.files.load_any_field]
        reads them).
    workers : int, optional
        Processes: ``1`` works in this process, ``0`` uses every core.
    **options
        Passed to [`pfields.calibrate`][pfields.calibrate] (``model``, ``loss``,
        ``max_pixels``, ...). Checked on the first file: a bad option fails every file
        alike, so it raises instead.

    Yields
    ------
    FileCalibration
        One per path, in the order given.

    Raises
    ------
    InvalidInputError
        A negative ``workers``, or options ``calibrate`` refuses.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InvalidInputError(f"workers must be an integer ≥ 0; got {workers!r}")
    names = [os.fspath(check_path(f"paths[{k}]", p)) for k, p in enumerate(as_list("paths", paths))]
    _check_options(options)
    count = min(workers or (os.cpu_count() or 1), len(names))
    if count <= 1:
        for name in names:
            yield _calibrate_one((name, options))
        return
    context = multiprocessing.get_context("spawn")  # forking after OpenCV threads can hang
    pool = context.Pool(count, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        yield from pool.imap(_calibrate_one, [(name, options) for name in names], chunksize=1)
        pool.close()
    finally:
        pool.terminate()  # a no-op when done; stops the workers when the consumer stopped
        pool.join()


def calibrate_images(
    paths: Sequence[str | os.PathLike[str]],
    checkpoint: str | os.PathLike[str],
    *,
    version: str | None = None,
    fields_dir: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Iterator[FileCalibration]:
    """Calibrate every image through a network; one result per image, in order, as done.

    The options are checked and the checkpoint loaded when this is called, then each
    image goes through
    [`pfields.torch.calibrate_image`][pfields.torch.image.calibrate_image] in this process
    (the network uses every core).

    Parameters
    ----------
    paths : sequence of path
        Image files ([`pfields.read_image`][pfields.read_image] reads them).
    checkpoint : path-like
        A PerspectiveNet checkpoint (an official file such as ``cvpr2023.pth``, or one
        written by ``PerspectiveNet.save_checkpoint``); nothing is downloaded.
    version : str, optional
        The checkpoint's version when its file name does not tell it.
    fields_dir : path-like, optional
        Also write each image's predicted field to ``fields_dir/NAME.npz`` (``NAME`` the
        image's stem), with the fitted camera and the network's version.
    **options
        Passed to ``calibrate_image`` and on to [`pfields.calibrate`][pfields.calibrate]
        (``model``, ``loss``, ``max_pixels``, ...); checked before the network is loaded.

    Returns
    -------
    iterator of FileCalibration
        One per path, in the order given, each computed when asked for. The report has one
        more key, ``network``: ``{"version", "camera"}`` (ParamNet's camera as
        [`pfields.dict_from_camera`][pfields.dict_from_camera], or ``None``).

    Raises
    ------
    ImportError
        Without PyTorch (``pip install "pfields[torch]"``).
    FileFormatError, InvalidInputError
        A checkpoint that cannot be loaded, a bad option.
    """
    items = as_list("paths", paths)
    for k, item in enumerate(items):
        check_path(f"paths[{k}]", item)
    names = [os.fspath(p) for p in items]
    weights = check_path("checkpoint", checkpoint)  # checked before torch is imported:
    if not weights.exists():  # what torch.load says
        raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), os.fspath(weights))
    if weights.is_dir():  # what from_checkpoint says
        raise FileFormatError(f"{weights} is a folder, not a torch checkpoint")
    if version is not None and not isinstance(version, str):
        raise InvalidTypeError(f"version must be a str or None; got {type(version).__name__}")
    calibrate_options = {k: v for k, v in options.items() if k != "model"}
    _check_options(options)
    out_dir = None if fields_dir is None else check_path("fields_dir", fields_dir)
    if out_dir is not None:
        stems = Counter(Path(name).stem for name in names)
        twice = sorted(stem for stem, count in stems.items() if count > 1)
        if twice:
            raise InvalidInputError(
                f"fields_dir: several images would write the same field file: "
                f"{', '.join(s + '.npz' for s in twice)}"
            )
    from . import torch as pft  # ImportError without PyTorch

    net = pft.PerspectiveNet.from_checkpoint(checkpoint, version=version)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    model = options.get("model")
    # checked and loaded above, now; the images one by one as the consumer asks
    return (_calibrate_image(pft, net, n, model, calibrate_options, out_dir) for n in names)


def _calibrate_image(
    pft: Any,
    net: Any,
    name: str,
    model: str | None,
    options: Mapping[str, Any],
    out_dir: Path | None,
) -> FileCalibration:
    from .calibration.report import report
    from .cameras import Pinhole, dict_from_camera
    from .io import save_field

    try:
        result = pft.calibrate_image(name, checkpoint=net, model=model or Pinhole.model, **options)
    except (PFieldsError, OSError) as error:
        return FileCalibration(name, None, _reason(name, error))
    except Exception as error:  # one bad image never stops the run (as in _calibrate_one)
        return FileCalibration(name, None, f"{type(error).__name__}: {error}")
    guess = result.prediction.camera
    network = {
        "version": result.version,
        "camera": None if guess is None else dict_from_camera(guess),
    }
    if out_dir is not None:
        meta = {"image": name, "network": result.version}
        camera = result.camera if result.calibration.success else None
        save_field(out_dir / f"{Path(name).stem}.npz", result.field, camera=camera, metadata=meta)
    return FileCalibration(name, {**report(result.calibration), "network": network})


def _check_options(options: Mapping[str, Any]) -> None:
    """Fail early on options that would fail every file (by fitting a tiny field)."""
    from .calibration import calibrate
    from .cameras import Pinhole
    from .fields import perspective_field

    probe = perspective_field(Pinhole.from_degrees(8, 6, vfov_deg=60))
    try:
        calibrate(probe, **options)
    except TypeError as error:  # an unknown keyword
        raise InvalidInputError(f"calibrate options: {error}") from None


def _calibrate_one(job: tuple[str, Mapping[str, Any]]) -> FileCalibration:
    from .calibration import calibrate
    from .calibration.report import report

    name, options = job
    try:
        field = load_any_field(name)
        return FileCalibration(name, report(calibrate(field, **options)))
    except (PFieldsError, OSError) as error:
        return FileCalibration(name, None, _reason(name, error))
    except Exception as error:  # one bad file never stops the run
        return FileCalibration(name, None, f"{type(error).__name__}: {error}")


def _reason(name: str, error: BaseException) -> str:
    """One line, without the file name the caller prints anyway."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return " ".join(str(error).split()).removeprefix(f"{Path(name)}: ")


def _worker_init(parent: int) -> None:
    """Ignore Ctrl-C (the parent handles it) and exit when the parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="pfields-parent-watch", daemon=True).start()
