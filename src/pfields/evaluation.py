"""Evaluation of predicted field files against ground truth: the engine of ``pfields evaluate``.

PRED and GT are two folders of ``.npz`` field files matched by file name, or two files:
pfields field files ([`pfields.save_field`][pfields.save_field]), plain ``up``/``latitude``
archives or the official network's output, as
[`pfields.interop.files.load_any_field`][pfields.interop.files.load_any_field] reads them
(two files may also be ``torch.save`` files). Each pair gives
[`pfields.field_errors`][pfields.field_errors]; the set is combined by
[`pfields.aggregate`][pfields.aggregate] and rendered as the paper's table (Up and Latitude:
mean, median, % below the threshold), as JSON or as CSV. A file that cannot be read, has no
partner, does not match its partner's shape or has no valid pixel is recorded by name in
the failures and skipped.

At scale: [`iter_rows`][pfields.evaluation.iter_rows] yields one row per pair in name
order while at most a few tasks of
``PAIRS_PER_TASK`` pairs are in flight, on local
processes or any ``concurrent.futures.Executor`` (a Dask client's, a Ray pool), so rows
can be written as they come (``pfields evaluate --csv`` / ``--jsonl``) and memory stays
bounded: per image only the summary numbers are kept, and the per-pixel errors only for
the ``"pooled"`` protocol (16 bytes per pixel: 10k pairs of 1024×768 need 126 GB — use
``"paper"`` or ``"evaluator"`` for large sets).

With ``pfields[fast]``, the per-pixel errors take the compiled kernel only in a job that
repays numba's import (``KERNEL_MIN_PIXELS`` pixels a process, or an executor given, or
numba imported already); smaller jobs take NumPy's passes. The results are the same bits.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import dataclasses
import io
import json
import math
import secrets
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np
from numpy.typing import NDArray

from ._checks import check_count, check_finite, check_path, is_choice
from .errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from .fields import PerspectiveField
from .io.fields import Buffers, field_shape, read_field
from .metrics import ErrorSummary, FieldErrors, Protocol, aggregate
from .metrics.summaries import image_errors
from .runner import Progress, executor_for, imap, pool_size, stopping

__all__ = [
    "COLUMNS",
    "KERNEL_MIN_PIXELS",
    "MIN_PAIRS_PER_PROCESS",
    "PAIRS_PER_TASK",
    "THREADS",
    "Evaluation",
    "Row",
    "csv_header",
    "csv_row",
    "evaluate_paths",
    "iter_rows",
    "json_row",
]

#: Pairs per task sent to a worker.
PAIRS_PER_TASK = 4
#: Local processes are started only for at least this many pairs each.
MIN_PAIRS_PER_PROCESS = 8
#: Pairs evaluated at once by threads of this process when no process is started: while
#: one thread computes a pair's errors, the other reads the next pair (the CRC, the reads
#: and NumPy's and the compiled kernels' passes release the GIL), so one process uses two
#: cores without the start of worker processes.
THREADS = 2

#: The compiled per-pixel errors (``pfields[fast]``) are used only by a job of at least this
#: many pixels per process (pairs × the first prediction's pixels): importing numba and
#: loading the kernel cost ≈ 0.5 s of CPU once per process, the kernel saves ≈ 14 ns a
#: float64 pixel (19 a float32 one) of NumPy's passes, and the load is serial while the
#: saving is shared by the two threads: 2²⁶ pixels is ≈ 85 pairs of 1024×768. Below it,
#: NumPy's passes (the same bits), unless this process has imported numba already. An
#: executor given (a cluster whose workers live on) keeps the kernels' own rule.
KERNEL_MIN_PIXELS = 1 << 26

#: The per-image columns of the CSV output.
COLUMNS = (
    "up_mean_deg",
    "up_median_deg",
    "up_within",
    "latitude_mean_deg",
    "latitude_median_deg",
    "latitude_within",
    "pixel_count",
)


@dataclass(frozen=True)
class Evaluation:
    """Per-image errors by name, failures by name, and the aggregate (``None`` if empty)."""

    errors: dict[str, FieldErrors]
    failures: dict[str, str]
    summary: ErrorSummary | None

    def as_dict(self) -> dict[str, Any]:
        """Per-image summaries, failures and the aggregate as plain Python values."""
        return {
            "summary": None if self.summary is None else self.summary.as_dict(),
            "images": {name: e.as_dict() for name, e in self.errors.items()},
            "failed": dict(self.failures),
        }

    def table(self, threshold_deg: float) -> str:
        """The paper's table (Up and Latitude: mean, median, % below the threshold)."""
        return _table(self, threshold_deg)

    def to_json(self, threshold_deg: float, protocol: str) -> str:
        """JSON: the protocol, the threshold and ``as_dict``."""
        return _json(self, threshold_deg, protocol)

    def to_csv(self) -> str:
        """CSV: one row per image, then the aggregate (name ``<protocol>``)."""
        return _csv(self)


def _pairs(pred: Path, gt: Path) -> tuple[list[tuple[str, Path, Path]], dict[str, str]]:
    """Matched (name, pred, gt) files and the names that have no partner."""
    if pred.is_file() and gt.is_file():
        return [(pred.name, pred, gt)], {}
    if not (pred.is_dir() and gt.is_dir()):
        raise InvalidInputError(
            f"PRED and GT must both be folders or both be files; got {pred} "
            f"({_kind(pred)}) and {gt} ({_kind(gt)})"
        )
    failures: dict[str, str] = {}
    pred_names = _field_names(pred, failures)
    gt_names = _field_names(gt, failures)
    pairs = [(n, pred / n, gt / n) for n in sorted(pred_names & gt_names)]
    for name in sorted(pred_names - gt_names):
        failures.setdefault(name, f"no ground truth {gt / name}")
    for name in sorted(gt_names - pred_names):
        failures.setdefault(name, f"no prediction {pred / name}")
    return pairs, dict(sorted(failures.items()))


def _field_names(folder: Path, failures: dict[str, str]) -> set[str]:
    """The names of a folder's field files: suffix ``.npz`` in any case (``a.NPZ`` too).

    Entries with that suffix that are not files (a folder ``x.npz``, a broken link) are
    failures, never skipped in silence.
    """
    names = set()
    for entry in folder.iterdir():
        if entry.suffix.lower() != ".npz":
            continue
        if entry.is_file():
            names.add(entry.name)
        else:
            failures.setdefault(entry.name, f"{entry} is {_kind(entry)}, not a field file")
    return names


def _kind(path: Path) -> str:
    if path.is_dir():
        return "a folder"
    if path.is_file():
        return "a file"
    return "missing"


def _load_mask(mask_dir: Path, name: str) -> NDArray[np.bool_]:
    stem = Path(name).stem
    for candidate in (mask_dir / f"{stem}.npy", mask_dir / f"{stem}.png"):
        if candidate.is_file():
            if candidate.suffix == ".npy":
                try:
                    data = np.load(candidate, allow_pickle=False)
                except Exception as error:
                    raise FileFormatError(
                        f"mask {candidate} is not a readable .npy ({error})"
                    ) from error
            else:
                from .io.images import read_image  # on first use: masks are rare

                data = read_image(candidate)
                if data.ndim == 3:
                    data = data.any(axis=-1)
            if data.dtype.kind not in "biuf":
                raise FileFormatError(f"mask {candidate} must hold numbers; got dtype {data.dtype}")
            if data.dtype.kind == "f" and not np.isfinite(data).all():
                # NaN != 0 is True: it would count as inside. Neither inside nor outside.
                bad = int(np.count_nonzero(~np.isfinite(data)))
                raise FileFormatError(
                    f"mask {candidate} holds {bad} NaN or infinite values: a mask is 0 "
                    "outside and non-zero inside (finite numbers or bools)"
                )
            return np.asarray(data != 0)
    raise FileFormatError(f"no mask {stem}.npy or {stem}.png in {mask_dir}")


@dataclass(frozen=True)
class Row:
    """The result of one pair: its errors, or why it failed (exactly one is set)."""

    name: str
    errors: FieldErrors | None = None
    failure: str | None = None


_EMPTY = np.empty(0, dtype=np.float64)
_EMPTY.setflags(write=False)


#: Per thread: the two fields' arrays, reused pair after pair (see ``_field``).
_local = threading.local()


def _buffers() -> tuple[Buffers, Buffers]:
    pair: tuple[Buffers, Buffers] | None = getattr(_local, "buffers", None)
    if pair is None:
        pair = _local.buffers = (Buffers(), Buffers())
    return pair


def _field(path: Path, buffers: Buffers | None) -> PerspectiveField:
    """``load_any_field(path)``; a pfields field file read into ``buffers``.

    A pfields field file is what ``load_any_field`` reads with ``load_field``: read here
    into the thread's reused arrays (``read_field``), it is the same field without 20 MiB
    of new pages a file. Anything else — and any file ``read_field`` refuses — goes
    through ``load_any_field``, so its result and its errors are ``load_any_field``'s
    (``pfields.interop`` is imported then, on first use: most runs never need it).
    """
    if buffers is not None:
        with contextlib.suppress(FileFormatError, OSError):
            return read_field(path, buffers)
    from .interop.files import load_any_field

    return load_any_field(path)


def _evaluate_one(
    name: str,
    pred: Path,
    gt: Path,
    mask_dir: Path | None,
    threshold_deg: float,
    pixels: bool,
    reuse: bool = False,
    compiled: bool = True,
) -> Row:
    buffers = _buffers() if reuse else (None, None)
    try:
        mask = None if mask_dir is None else _load_mask(mask_dir, name)
        fields = _field(pred, buffers[0]), _field(gt, buffers[1])
        errors = image_errors(*fields, mask, threshold_deg, compiled)
    except PFieldsError as error:
        return Row(name, failure=str(error))
    except MemoryError:
        return Row(name, failure="out of memory while evaluating this pair")
    except Exception as error:  # one malformed file never ends the run
        return Row(name, failure=f"{type(error).__name__}: {error}")
    if not pixels:  # the per-pixel arrays only matter to the pooled protocol
        errors = dataclasses.replace(errors, up_errors=_EMPTY, latitude_errors=_EMPTY)
    return Row(name, errors=errors)


def _evaluate_task(
    task: tuple[list[tuple[str, Path, Path]], Path | None, float, bool, str, bool, bool],
) -> list[Row]:
    # the fifth: unique per run (Dask keys); the sixth: reuse arrays (own threads,
    # processes); the last: the compiled kernel (``_kernel_repays``)
    pairs, mask_dir, threshold_deg, pixels, _, reuse, compiled = task
    return [
        _evaluate_one(n, p, g, mask_dir, threshold_deg, pixels, reuse, compiled)
        for n, p, g in pairs
    ]


def _kernel_repays(
    pairs: list[tuple[str, Path, Path]], processes: int, executor_given: bool
) -> bool:
    """Whether the job's pairs take the compiled kernel (``KERNEL_MIN_PIXELS``).

    Always with an executor given (its workers may live on) or in a process that has
    imported numba already; else when the pairs times the first prediction's pixels (from
    its header; a file pfields cannot read as a field file counts as none) reach
    ``KERNEL_MIN_PIXELS`` per process.
    """
    if executor_given or (processes == 1 and "numba" in sys.modules):
        return True
    if not pairs:
        return False
    try:
        shape = field_shape(pairs[0][1])
    except (PFieldsError, OSError):
        return False
    return len(pairs) * math.prod(shape) >= KERNEL_MIN_PIXELS * processes


def iter_rows(
    pred: Path,
    gt: Path,
    *,
    mask_dir: Path | None = None,
    threshold_deg: float = 5.0,
    keep_pixels: bool = False,
    executor: concurrent.futures.Executor | None = None,
    workers: int = 1,
    threads: int = THREADS,
    progress: bool = False,
    stream: TextIO | None = None,
) -> Iterator[Row]:
    """One [`Row`][pfields.evaluation.Row] per file name, in name order, as pairs finish.

    Parameters
    ----------
    pred, gt : Path
        Two folders of ``.npz`` field files matched by name, or two files.
    mask_dir : Path, optional
        Folder of masks ``NAME.npy`` or ``NAME.png`` (``NAME`` the field file's stem).
    threshold_deg : float, optional
        Threshold of the ``*_within`` fractions, degrees.
    keep_pixels : bool, optional
        Keep the per-pixel errors in each row's ``FieldErrors`` (needed by the
        ``"pooled"`` protocol; 16 bytes per pixel).
    executor : concurrent.futures.Executor, optional
        Where the pairs are evaluated (its workers must reach the same paths); default
        ``workers`` local processes.
    workers : int, optional
        Without ``executor``: local processes (``0``: one per core; ``1``: this process);
        started only for at least
        ``MIN_PAIRS_PER_PROCESS`` pairs each.
    threads : int, optional
        When the pairs are evaluated in this process (no ``executor``, no process
        started): how many at once, by threads (default ``THREADS``, 2; ``1``: one after
        the other). The rows, and so every output, are the same whatever the number.
    progress : bool, optional
        Draw a progress bar (pairs, rate, ETA) on ``stream`` (default ``sys.stderr``).

    Raises
    ------
    InvalidInputError
        When PRED and GT are not two folders or two files.
    KeyboardInterrupt, pfields.runner.Terminated
        On Ctrl-C or ``SIGTERM`` (local workers are ended at once).
    """
    t = check_finite("threshold_deg", threshold_deg)
    threads = check_count("threads", threads, 1, 64)
    pairs, failures = _pairs(check_path("pred", pred), check_path("gt", gt))
    missing = dict(failures)
    masks = None if mask_dir is None else check_path("mask_dir", mask_dir)
    bar = Progress(len(pairs), stream or sys.stderr, progress, unit="pairs")
    try:
        with (
            stopping(),
            executor_for(
                executor,
                workers,
                len(pairs),
                min_items_per_process=MIN_PAIRS_PER_PROCESS,
                preload=(__name__,),
            ) as pool,
            _threads(pool, min(threads, len(pairs))) as local,
        ):
            run = secrets.token_hex(8)
            runner = pool if local is None else local
            # one pair a task on threads (they share the pairs evenly to the last one)
            size = PAIRS_PER_TASK if local is None else 1
            # arrays reused in own threads and processes, not in the threads of an executor
            # given (they would keep them after the run)
            reuse = executor is None
            compiled = _kernel_repays(pairs, pool_size(pool), executor is not None)
            tasks = (
                (pairs[i : i + size], masks, t, keep_pixels, run, reuse, compiled)
                for i in range(0, len(pairs), size)
            )
            names = sorted(missing)
            for rows in imap(runner, _evaluate_task, tasks, window=2 * pool_size(runner) + 2):
                for row in rows:
                    while names and names[0] < row.name:  # unmatched names, in their place
                        name = names.pop(0)
                        yield Row(name, failure=missing[name])
                    bar.advance(1)
                    yield row
            bar.close()
            for name in names:
                yield Row(name, failure=missing[name])
    finally:
        _local.__dict__.pop("buffers", None)  # this thread's, when it ran pairs itself


@contextlib.contextmanager
def _threads(
    pool: concurrent.futures.Executor | None, count: int
) -> Iterator[concurrent.futures.ThreadPoolExecutor | None]:
    """``count`` threads of this process when the work stays here (``pool`` None), else None.

    On the way out, the pairs not started are cancelled and the running ones finished.
    """
    if pool is not None or count < 2:
        yield None
        return
    local = concurrent.futures.ThreadPoolExecutor(count, thread_name_prefix="pfields-evaluate")
    try:
        yield local
    finally:
        local.shutdown(wait=True, cancel_futures=True)


def evaluate_paths(
    pred: Path,
    gt: Path,
    *,
    mask_dir: Path | None = None,
    threshold_deg: float = 5.0,
    protocol: str = "paper",
    executor: concurrent.futures.Executor | None = None,
    workers: int = 1,
    threads: int = THREADS,
    progress: bool = False,
    on_row: Callable[[Row], None] | None = None,
) -> Evaluation:
    """Evaluate field files; the engine of ``pfields evaluate`` (no printing).

    Parameters
    ----------
    pred, gt : Path
        Two folders of ``.npz`` field files matched by name, or two files.
    mask_dir : Path, optional
        Folder of masks ``NAME.npy`` or ``NAME.png`` (``NAME`` the field file's stem).
    threshold_deg : float, optional
        Threshold of the ``*_within`` fractions, degrees.
    protocol : {"paper", "pooled", "evaluator"}, optional
        Passed to [`pfields.aggregate`][pfields.aggregate].
    executor, workers, threads, progress
        As in [`iter_rows`][pfields.evaluation.iter_rows].
    on_row : callable, optional
        Called with every [`Row`][pfields.evaluation.Row] as it comes (e.g. to write it).

    Returns
    -------
    Evaluation
        ``errors`` and ``failures`` keyed by file name, and the aggregate. The
        ``FieldErrors`` keep their per-pixel arrays only for ``protocol="pooled"``.

    Raises
    ------
    InvalidInputError
        When PRED and GT are not two folders or two files, or for an unknown protocol.
    """
    if not is_choice(protocol, ("paper", "pooled", "evaluator")):
        raise InvalidInputError(
            f'protocol must be one of ("paper", "pooled", "evaluator"); got {protocol!r}'
        )
    if on_row is not None and not callable(on_row):
        raise InvalidTypeError(f"on_row must be callable or None; got {type(on_row).__name__}")
    errors: dict[str, FieldErrors] = {}
    failures: dict[str, str] = {}
    rows = iter_rows(
        pred,
        gt,
        mask_dir=mask_dir,
        threshold_deg=threshold_deg,
        keep_pixels=protocol == "pooled",
        executor=executor,
        workers=workers,
        threads=threads,
        progress=progress,
    )
    for row in rows:
        if row.errors is not None:
            errors[row.name] = row.errors
        else:
            failures[row.name] = str(row.failure)
        if on_row is not None:
            on_row(row)
    chosen = cast(Protocol, protocol)
    summary = aggregate(list(errors.values()), chosen) if errors else None
    return Evaluation(errors, dict(sorted(failures.items())), summary)


def csv_header() -> str:
    """The CSV header line (no newline)."""
    return ",".join(("name", *COLUMNS))


def csv_row(name: str, values: FieldErrors | ErrorSummary) -> str:
    """One CSV line (no newline): the name, then ``COLUMNS``."""
    if not isinstance(name, str):
        raise InvalidTypeError(f"name must be a str; got {type(name).__name__}")
    if not isinstance(values, FieldErrors | ErrorSummary):
        raise InvalidTypeError(
            f"values must be a FieldErrors or an ErrorSummary; got {type(values).__name__}"
        )
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="").writerow(
        (name, *(repr(getattr(values, c)) for c in COLUMNS))
    )
    return buffer.getvalue()


def json_row(row: Row) -> str:
    """One JSON line (no newline): the name and the errors, or the name and ``"failed"``."""
    if not isinstance(row, Row):
        raise InvalidTypeError(f"row must be an evaluation Row; got {type(row).__name__}")
    if row.errors is not None:
        return json.dumps({"name": row.name, **row.errors.as_dict()}, allow_nan=False)
    return json.dumps({"name": row.name, "failed": row.failure})


def _table(result: Evaluation, threshold_deg: float) -> str:
    s = result.summary
    if s is None:
        return "no image could be evaluated"
    t = f"{threshold_deg:g}"
    lines = [
        f"{s.images} image(s), {s.pixel_count} pixels; protocol {s.protocol}"
        + (f"; {len(result.failures)} failed" if result.failures else ""),
        f"{'':10}{'mean (°)':>10}{'median (°)':>12}{f'< {t}° (%)':>12}",
        f"{'Up':10}{s.up_mean_deg:10.3f}{s.up_median_deg:12.3f}{100 * s.up_within:12.2f}",
        f"{'Latitude':10}{s.latitude_mean_deg:10.3f}{s.latitude_median_deg:12.3f}"
        f"{100 * s.latitude_within:12.2f}",
    ]
    return "\n".join(lines)


def _json(result: Evaluation, threshold_deg: float, protocol: str) -> str:
    payload = {
        "protocol": protocol,
        "threshold_deg": threshold_deg,
        **result.as_dict(),
    }
    return json.dumps(payload, indent=2, allow_nan=False)


def _csv(result: Evaluation) -> str:
    lines = [csv_header()]
    lines += [csv_row(name, e) for name, e in result.errors.items()]
    if result.summary is not None:
        lines.append(csv_row(f"<{result.summary.protocol}>", result.summary))
    return "\n".join(lines)
