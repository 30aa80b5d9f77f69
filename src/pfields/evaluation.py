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
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ._checks import check_path
from .errors import FileFormatError, InvalidInputError, PFieldsError
from .interop.files import load_any_field
from .io import read_image
from .metrics import ErrorSummary, FieldErrors, Protocol, aggregate, field_errors

__all__ = ["COLUMNS", "Evaluation", "evaluate_paths"]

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
    pred_names = {p.name for p in pred.glob("*.npz") if p.is_file()}
    gt_names = {p.name for p in gt.glob("*.npz") if p.is_file()}
    pairs = [(n, pred / n, gt / n) for n in sorted(pred_names & gt_names)]
    failures = {n: f"no ground truth {gt / n}" for n in sorted(pred_names - gt_names)}
    failures.update({n: f"no prediction {pred / n}" for n in sorted(gt_names - pred_names)})
    return pairs, failures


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
                data = read_image(candidate)
                if data.ndim == 3:
                    data = data.any(axis=-1)
            if data.dtype.kind not in "biuf":
                raise FileFormatError(f"mask {candidate} must hold numbers; got dtype {data.dtype}")
            return np.asarray(data != 0)
    raise FileFormatError(f"no mask {stem}.npy or {stem}.png in {mask_dir}")


def evaluate_paths(
    pred: Path,
    gt: Path,
    *,
    mask_dir: Path | None = None,
    threshold_deg: float = 5.0,
    protocol: str = "paper",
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

    Returns
    -------
    Evaluation
        ``errors`` and ``failures`` keyed by file name, and the aggregate.

    Raises
    ------
    InvalidInputError
        When PRED and GT are not two folders or two files.
    """
    pairs, failures = _pairs(check_path("pred", pred), check_path("gt", gt))
    masks = None if mask_dir is None else check_path("mask_dir", mask_dir)
    errors: dict[str, FieldErrors] = {}
    for name, p, g in pairs:
        try:
            mask = None if masks is None else _load_mask(masks, name)
            errors[name] = field_errors(
                load_any_field(p), load_any_field(g), mask=mask, threshold_deg=threshold_deg
            )
        except (PFieldsError, ValueError, TypeError, OSError) as error:
            failures[name] = str(error)
    chosen = cast(Protocol, protocol)
    summary = aggregate(list(errors.values()), chosen) if errors else None
    return Evaluation(errors, dict(sorted(failures.items())), summary)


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
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(("name", *COLUMNS))
    for name, e in result.errors.items():
        writer.writerow((name, *(repr(getattr(e, c)) for c in COLUMNS)))
    if result.summary is not None:
        s = result.summary
        writer.writerow((f"<{s.protocol}>", *(repr(getattr(s, c)) for c in COLUMNS)))
    return buffer.getvalue().rstrip("\n")
