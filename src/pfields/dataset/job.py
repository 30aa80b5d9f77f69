"""Running a dataset job: every view of every panorama, resumable, on any executor."""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import json
import os
import secrets
import shutil
import sys
import time
from collections.abc import Iterator
from typing import Any, TextIO

from ..errors import PFieldsError
from ..io import save_field, write_image
from ..runner import (
    Progress,
    Store,
    executor_for,
    imap,
    match_opencv_threads,
    open_store,
    pool_size,
    stopping,
)
from .config import DatasetConfig, check_settings
from .decoded import decoded, drop, shared_folder
from .media import UnusablePanorama, encode_compact, write_view
from .sources import Panorama, Source, discover, fingerprint
from .views import make_view, view_camera, view_files, view_record

__all__ = [
    "FAILED",
    "MANIFEST",
    "MIN_VIEWS_PER_PROCESS",
    "SOURCES",
    "VIEWS_PER_TASK",
    "Summary",
    "generate",
]

#: The manifest file in the output folder.
MANIFEST = "manifest.jsonl"
#: Panoramas that could not be used, one JSON object a line (``panorama``, ``reason``).
FAILED = "failed.jsonl"
#: The fingerprint of every panorama the views were made from: panorama file →
#: ``{"size", "sha256"}`` (written before any view of a run).
SOURCES = "sources.json"
#: Views of one panorama per task, at least and at most. Within these bounds a task is
#: a quarter of each worker's share of the views still to hand out (guided
#: self-scheduling): large at first, small at the end, so that the workers finish
#: together (the panorama is read once per task, or not at all when the worker holds it).
VIEWS_PER_TASK = (2, 64)
#: Local processes are started only for at least this many views each (~0.3 s of work,
#: the cost of starting one).
MIN_VIEWS_PER_PROCESS = 16
#: Manifest records per task of a panorama with nothing to render.
_RECORDS_PER_TASK = 64
#: Panoramas fingerprinted per task.
_PANORAMAS_PER_CHECK = 16


# -- the work of one task (runs in a worker) ----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Task:
    panorama: Panorama
    indices: tuple[int, ...]  # the views to render (none: only records)
    records: tuple[int, int]  # the manifest lines of views start … stop − 1
    source: dict[str, Any]  # the panorama's fingerprint, in its manifest lines
    cache: str | None  # a folder of decoded panoramas the machine's workers share, or None
    config: DatasetConfig
    out: str
    run: str  # unique per run: executors that cache by arguments (Dask) never reuse a task


_LAST: tuple[str, Any] | None = None  # the panorama a worker read last: (url, pixels)
_STORES: dict[str, Store] = {}


def _store(location: str) -> Store:
    if location not in _STORES:
        _STORES[location] = open_store(location)
    return _STORES[location]


def _panorama_pixels(task: _Task) -> Any:
    global _LAST
    url = task.panorama.url
    if _LAST is None or _LAST[0] != url:
        _LAST = None  # free the previous one before reading the next
        _LAST = (url, decoded(url, task.cache, task.source.get("sha256")))
    return _LAST[1]


def _forget_panorama() -> None:
    global _LAST
    _LAST = None


def _unreadable(pano: Panorama, error: Exception) -> str:
    """The reason recorded for a panorama that cannot be read."""
    detail = str(error).split(": ", 1)[-1] if str(error).startswith(pano.url) else str(error)
    unreadable = "not a readable image"
    return unreadable if detail == unreadable else f"{unreadable} ({detail})"


def _render(task: _Task) -> tuple[str, int, str | None, str]:
    """Render and write the task's views and compute its manifest lines.

    Returns (panorama file, views written, error or None, the lines of ``task.records``).
    """
    pano = task.panorama
    if not task.indices:
        return pano.file, 0, None, _records(task)
    try:
        pixels = _panorama_pixels(task)
    except UnusablePanorama as error:
        return pano.file, 0, str(error), ""
    except (PFieldsError, OSError) as error:
        return pano.file, 0, _unreadable(pano, error), ""
    match_opencv_threads()
    done, failure = _render_views(task, pixels)
    return pano.file, done, failure, "" if failure is not None else _records(task)


def _render_views(task: _Task, pixels: Any) -> tuple[int, str | None]:
    """Render and write the views of ``task.indices``: (views written, error)."""
    config, pano = task.config, task.panorama
    store = _store(task.out)
    done = 0
    for index in task.indices:
        camera, yaw = view_camera(config, pano.name, index)
        try:
            image, field = make_view(
                pixels,
                camera,
                yaw,
                interpolation=config.interpolation,
                field_dtype=config.field_dtype,
            )
        except PFieldsError as error:  # e.g. a panorama too large for OpenCV's remap
            return done, f"cannot render view {index} ({error})"
        image_key, field_key = view_files(config, pano.name, index)
        # The image first, then the field: the last file written marks the view finished.
        with store.writing(image_key) as tmp:
            write_view(tmp, image, config.image_format)
        if field_key is not None:
            with store.writing(field_key) as tmp:
                if config.fields == "compact":
                    write_image(tmp, encode_compact(field))
                else:
                    meta = {"panorama": pano.file, "view": index, "yaw": yaw}
                    save_field(tmp, field, camera=camera, metadata=meta)
        done += 1
    return done, None


def _records(task: _Task) -> str:
    """The manifest lines of the task's views ``records[0] … records[1] − 1``."""
    config, pano, source = task.config, task.panorama, task.source
    lines = []
    for index in range(*task.records):
        camera, yaw = view_camera(config, pano.name, index)
        record = view_record(config, pano.file, index, camera, yaw)
        record["panorama_size"] = source.get("size")
        record["panorama_sha256"] = source.get("sha256")
        lines.append(json.dumps(record, sort_keys=True) + "\n")
    return "".join(lines)


# -- the summary --------------------------------------------------------------------------------


@dataclasses.dataclass
class Summary:
    """What a run did.

    Attributes
    ----------
    panoramas : int
        Panorama files found (duplicates included).
    written : int
        Views written by this run.
    skipped : int
        Views already finished before it.
    failed : dict
        Panorama file → reason, for every panorama left out (this run's failures, files
        with the name of another, and those that failed in an earlier run and were not
        retried); also in ``failed.jsonl``.
    changed : list of str
        Panoramas whose content changed since their views were made (size or SHA-256
        against ``sources.json``): their old views were removed and rendered again.
    ignored : list of str
        Files in the folder that are not panoramas (their suffix).
    seconds : float
        Wall-clock time of the run.
    workers : int
        Tasks run at once (1 in this process).
    """

    panoramas: int = 0
    written: int = 0
    skipped: int = 0
    failed: dict[str, str] = dataclasses.field(default_factory=dict)
    changed: list[str] = dataclasses.field(default_factory=list)
    ignored: list[str] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    workers: int = 1

    def as_dict(self) -> dict[str, Any]:
        """Every attribute as plain Python values."""
        return dataclasses.asdict(self)

    def report(self) -> list[str]:
        """The lines ``pfields dataset`` prints: each failure by name, then the counts."""
        lines = [f"skipped {name}: {reason}" for name, reason in sorted(self.failed.items())]
        lines += [
            f"re-rendered {name}: it changed since its views were made" for name in self.changed
        ]
        if self.ignored:
            shown = ", ".join(self.ignored[:5]) + (", …" if len(self.ignored) > 5 else "")
            lines.append(f"ignored {len(self.ignored)} file(s) that are not panoramas: {shown}")
        rate = self.written / self.seconds if self.seconds > 0 else 0.0
        lines.append(
            f"{self.panoramas - len(self.failed)} of {self.panoramas} panoramas, "
            f"{self.written} views written, {self.skipped} already done, "
            f"{len(self.failed)} failed, {self.seconds:.1f} s ({rate:.1f} views/s, "
            f"{self.workers} worker{'s' if self.workers != 1 else ''})"
        )
        return lines


# -- the run ------------------------------------------------------------------------------------


def _finished(store: Store, config: DatasetConfig) -> dict[str, set[int]]:
    """Finished views by panorama name: the image and (when stored) the field exist."""

    def listed(prefix: str) -> set[str]:
        return {k[len(prefix) + 1 :].rpartition(".")[0] for k in store.files(prefix)}

    stems = listed("images")
    if config.fields != "none":
        stems &= listed("fields")
    done: dict[str, set[int]] = {}
    for stem in stems:
        name, _, index = stem.rpartition("_")
        if name and index.isdigit():
            done.setdefault(name, set()).add(int(index))
    return done


def _read_failed(store: Store) -> dict[str, str]:
    if not store.exists(FAILED):
        return {}
    failed = {}
    for number, line in enumerate(store.read_text(FAILED).splitlines(), 1):
        try:
            entry = json.loads(line)
            failed[str(entry["panorama"])] = str(entry["reason"])
        except (ValueError, KeyError, TypeError) as error:
            raise PFieldsError(
                f"{store.url(FAILED)} line {number} is malformed ({error})"
            ) from error
    return failed


def _write_failed(store: Store, failed: dict[str, str]) -> None:
    if not failed:
        store.remove(FAILED)
        return
    lines = (
        json.dumps({"panorama": k, "reason": v}, sort_keys=True) for k, v in sorted(failed.items())
    )
    store.write_text(FAILED, "".join(line + "\n" for line in lines))


def _read_sources(store: Store) -> dict[str, dict[str, Any]]:
    """The fingerprints recorded by earlier runs (none for a dataset made before them)."""
    if not store.exists(SOURCES):
        return {}
    try:
        recorded = json.loads(store.read_text(SOURCES))
    except (ValueError, RecursionError) as error:
        raise PFieldsError(f"{store.url(SOURCES)} is not valid JSON ({error})") from None
    if not isinstance(recorded, dict) or not all(isinstance(v, dict) for v in recorded.values()):
        raise PFieldsError(f"{store.url(SOURCES)} is not a panorama → fingerprint object")
    return recorded


def _fingerprints(chunk: tuple[tuple[Panorama, ...], str]) -> list[dict[str, Any] | str]:
    """The fingerprint of each panorama of a chunk, or the reason it cannot be read."""
    panoramas, _ = chunk  # (the run's token: executors that cache by arguments never reuse)
    out: list[dict[str, Any] | str] = []
    for pano in panoramas:
        try:
            out.append(fingerprint(pano.url))
        except (OSError, PFieldsError) as error:
            out.append(_unreadable(pano, error))
    return out


def _check_sources(
    store: Store,
    config: DatasetConfig,
    active: list[Panorama],
    done: dict[str, set[int]],
    failed: dict[str, str],
    executor: concurrent.futures.Executor | None,
    window: int,
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """Fingerprint the panoramas; the views of one that changed are removed (re-rendered).

    The panoramas are read (SHA-256) on ``executor``, where they are rendered, in chunks
    of ``_PANORAMAS_PER_CHECK``. Returns the fingerprints (recorded in ``SOURCES`` before
    any view is rendered, so an interrupted run never leaves old views beside new ones)
    and the changed panoramas. A panorama that cannot be read is added to ``failed``.
    """
    recorded = _read_sources(store)
    current: dict[str, dict[str, Any]] = {}
    changed: list[str] = []
    run = secrets.token_hex(8)
    chunks = (
        (tuple(active[i : i + _PANORAMAS_PER_CHECK]), run)
        for i in range(0, len(active), _PANORAMAS_PER_CHECK)
    )
    results = (r for rs in imap(executor, _fingerprints, chunks, window=window) for r in rs)
    for pano, result in zip(active, results, strict=True):
        if isinstance(result, str):
            failed.setdefault(pano.file, result)
            continue
        current[pano.file] = result
        if pano.file in recorded and recorded[pano.file] != current[pano.file]:
            changed.append(pano.file)
            for index in sorted(done.pop(pano.name, ())):
                for key in view_files(config, pano.name, index):
                    if key is not None:
                        store.remove(key)
    if current != {k: recorded.get(k) for k in current}:
        store.write_text(SOURCES, json.dumps({**recorded, **current}, indent=1, sort_keys=True))
    return current, changed


def _tasks(
    panoramas: list[Panorama],
    done: dict[str, set[int]],
    config: DatasetConfig,
    out: str,
    sources: dict[str, dict[str, Any]],
    workers: int,
    cache: str | None,
) -> Iterator[_Task]:
    """Every panorama's tasks, drawn lazily: its unfinished views and all its records.

    A task renders up to a quarter of each worker's share of the views not yet handed
    out (within ``VIEWS_PER_TASK``; the last views of a panorama are not left to a task
    of their own below the minimum) and computes the manifest lines of its views and of
    the finished ones just before them; the other finished views' lines are tasks of
    ``_RECORDS_PER_TASK`` lines that read nothing.
    """
    run = secrets.token_hex(8)
    views = config.views_per_panorama
    low, high = VIEWS_PER_TASK
    unfinished = {
        p.name: views - len({i for i in done.get(p.name, ()) if i < views}) for p in panoramas
    }
    left = sum(unfinished.values())

    def size(remaining: int) -> int:
        wanted = min(high, max(low, -(-left // (4 * workers))))
        return remaining if remaining - wanted < low else wanted

    for pano in panoramas:
        finished = done.get(pano.name, set())
        remaining = unfinished[pano.name]

        def task(indices: list[int], start: int, stop: int, pano: Panorama = pano) -> _Task:
            source = sources[pano.file]
            return _Task(pano, tuple(indices), (start, stop), source, cache, config, out, run)

        start, wanted = 0, size(remaining)
        chunk: list[int] = []
        for index in range(views) if remaining else ():
            if index in finished:
                if not chunk and index + 1 - start >= _RECORDS_PER_TASK:
                    yield task([], start, index + 1)
                    start = index + 1
                continue
            chunk.append(index)
            if len(chunk) == wanted:
                remaining -= wanted
                left -= wanted
                yield task(chunk, start, index + 1)
                start, chunk = index + 1, []
                if not remaining:
                    break
                wanted = size(remaining)
        for first in range(start, views, _RECORDS_PER_TASK):
            yield task([], first, min(first + _RECORDS_PER_TASK, views))


def generate(
    config: DatasetConfig,
    panoramas: Source,
    out: str | os.PathLike[str],
    *,
    executor: concurrent.futures.Executor | None = None,
    workers: int = 1,
    recursive: bool = False,
    retry_failed: bool = False,
    progress: bool = True,
    stream: TextIO | None = None,
) -> Summary:
    """Make, complete or extend a dataset of views and exact fields from panoramas.

    Parameters
    ----------
    config : DatasetConfig
        The settings.
    panoramas : path, URL or iterable of them
        A folder of panoramas (or an fsspec URL of one), or the panorama files.
    out : path or URL
        Output folder (created if needed; an fsspec URL such as ``s3://bucket/set`` or
        ``memory://set``). Views already finished there are skipped, a dataset with fewer
        views per panorama is extended, one made with other settings is refused. Each
        panorama's size and SHA-256 are recorded (``sources.json``, and in the manifest);
        the views of a panorama whose content changed since are removed and rendered
        again (``Summary.changed``), so old and new views are never mixed.
    executor : concurrent.futures.Executor, optional
        Where the tasks run: a Dask client's ``client.get_executor()``, a
        ``ProcessPoolExecutor``, a Ray pool wrapped in
        [`PoolExecutor`][pfields.runner.workers.PoolExecutor]… Its workers must reach the
        panoramas and ``out`` at the same paths or URLs. Default: ``workers`` local
        processes.
    workers : int, optional
        Without ``executor``: local processes (``0``: one per core; ``1``: this
        process). Processes are started only for at least
        ``MIN_VIEWS_PER_PROCESS`` views each.
    recursive : bool, optional
        Find panoramas in subfolders too (names keep the relative path).
    retry_failed : bool, optional
        Try again the panoramas ``failed.jsonl`` lists (by default they are left out).
    progress : bool, optional
        Draw a progress bar (views, rate, ETA) on ``stream``.
    stream : text file, optional
        Where the bar goes; default ``sys.stderr``.

    Returns
    -------
    Summary
        Counts, failures and time.

    Raises
    ------
    PFieldsError
        A folder that is missing or a file, other settings, a folder in use by another
        run.
    KeyboardInterrupt, pfields.runner.Terminated
        On Ctrl-C or ``SIGTERM``: queued work is cancelled, local workers ended, no file
        is left half-written; a new run with the same arguments resumes.
    OSError
        When the output cannot be written (permissions, disk full).

    Notes
    -----
    The unit of work is one view, grouped in tasks of 2 to 64 views of one panorama
    (``VIEWS_PER_TASK``): a quarter of each worker's share of what is left, so the tasks
    shrink towards the end and the workers finish together. A task also computes its
    views' manifest lines, so that nothing is left after the last one but writing the
    manifest. The panorama is read once per task, or once for consecutive tasks on one
    worker. The output does not depend on the executor: each view's camera is a
    function of the seed, the panorama's name and the view's index. Tasks are drawn
    lazily, so memory stays bounded whatever ``views_per_panorama``.
    """
    report = stream or sys.stderr
    start = time.perf_counter()
    if not isinstance(config, DatasetConfig):
        raise PFieldsError(f"config must be a DatasetConfig; got {type(config).__name__}")
    store = open_store(out)
    kind = store.kind()
    if kind == "file":
        raise PFieldsError(f"output {store.location} is a file, not a folder")
    store.makedirs()
    summary = Summary()
    with store.lock():
        found, summary.ignored, duplicates = discover(panoramas, recursive=recursive)
        check_settings(store, config)
        store.remove_stale()  # left by an interrupted run; never under a final name
        summary.panoramas = len(found) + len(duplicates)
        earlier = _read_failed(store)
        failed: dict[str, str] = dict(duplicates)
        if not retry_failed:
            failed.update({k: v for k, v in earlier.items() if k not in failed})
        active = [p for p in found if p.file not in failed]
        done = _finished(store, config)
        views = config.views_per_panorama
        finished = sum(len({i for i in done.get(p.name, ()) if i < views}) for p in active)
        bar: Progress | None = None
        cache: str | None = None
        try:
            with (
                stopping(),
                executor_for(
                    executor,
                    workers,
                    len(active) * views - finished,  # before the changed panoramas' views
                    min_items_per_process=MIN_VIEWS_PER_PROCESS,
                    preload=(__name__,),
                ) as pool,
            ):
                summary.workers = pool_size(pool)
                window = 2 * summary.workers + 2
                sources, summary.changed = _check_sources(
                    store, config, active, done, failed, pool, window
                )
                active = [p for p in active if p.file not in failed]
                finished = sum(len({i for i in done.get(p.name, ()) if i < views}) for p in active)
                todo = len(active) * views - finished
                summary.skipped = finished
                bar = Progress(todo, report, progress, unit="views")
                # The workers on this machine (a local pool's, a Dask LocalCluster's) share
                # each panorama's decoded pixels (one decode a panorama, not one a worker;
                # workers elsewhere do not find the folder and decode for themselves); a
                # panorama's copy is removed once its tasks are back.
                cache = shared_folder() if pool is not None else None
                tasks = _tasks(
                    active, done, config, store.location, sources, summary.workers, cache
                )
                with (
                    store.writing(MANIFEST) as tmp,
                    open(tmp, "w", encoding="utf-8") as manifest,
                ):
                    # The results come in order; a panorama that fails drops its lines.
                    current, mark = "", 0
                    for name, count, error, lines in imap(pool, _render, tasks, window=window):
                        summary.written += count
                        bar.advance(count)
                        if name != current:
                            drop(cache, (sources.get(current) or {}).get("sha256"))
                            current, mark = name, manifest.tell()
                        if error is not None and name not in failed:
                            failed[name] = error
                            manifest.seek(mark)
                            manifest.truncate()
                        if name not in failed:
                            manifest.write(lines)
                    bar.close()
                _write_failed(store, {k: v for k, v in failed.items() if k not in duplicates})
        except BaseException:  # Ctrl-C, SIGTERM, a failed write: the pool is ended by now
            if bar is not None:
                bar.close()
            with contextlib.suppress(OSError):
                store.remove_stale()  # this run's temporaries
            raise
        finally:
            _forget_panorama()
            if cache is not None:
                shutil.rmtree(cache, ignore_errors=True)
    summary.failed = dict(sorted(failed.items()))
    summary.seconds = time.perf_counter() - start
    return summary
