"""Errors of one field (mean, median, fraction below a threshold) and over a data set."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_bool, check_finite, is_choice
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from .per_pixel import check_pair, over_items, selected_errors, selection

__all__ = ["ErrorSummary", "FieldErrors", "Protocol", "aggregate", "field_errors"]

Protocol = Literal["paper", "pooled", "evaluator"]
_PROTOCOLS = ("paper", "pooled", "evaluator")


def _summary_deg(errors: NDArray[np.float64], threshold: float) -> tuple[float, float, float]:
    """Mean and median in degrees and the fraction strictly below ``threshold`` radians."""
    mean = float(np.mean(errors))
    return (
        math.degrees(mean),
        math.degrees(_median(errors, mean)),
        float(np.count_nonzero(errors < threshold)) / errors.size,
    )


#: Fewer values than this: ``_median`` partitions them all (below, a sample costs more than
#: it saves).
_SELECT_MIN = 1 << 15
#: About this many values in ``_middle``'s sample.
_SAMPLE = 1 << 13


def _median(errors: NDArray[np.float64], mean: float) -> float:
    """``np.median(errors)``, bit for bit, in fewer passes than its three selections.

    ``np.median`` partitions at the two middle ranks and at the last (to find a NaN);
    with a finite ``mean`` there is no NaN (nor infinity), so the two middle values are
    enough: from ``_middle`` (a sample's bracket, then a partition of the values inside
    it: 0.8 against 2.3 ms on 786k values) where it can, else from one partition at
    ``n // 2`` and the largest value below it. Averaged as ``np.median`` averages them
    (``(a + b) / 2``).
    """
    n = errors.size
    if n == 0 or not math.isfinite(mean):
        return float(np.median(errors))
    k = n // 2
    middle = _middle(errors, k) if n >= _SELECT_MIN else None
    if middle is None:
        part = np.partition(errors, k)
        middle = (part[:k].max() if n % 2 == 0 else part[k], part[k])
    low, high = middle
    if n % 2:
        return float(high)
    return float((low + high) / 2)


def _middle(errors: NDArray[np.float64], k: int) -> tuple[Any, Any] | None:
    """The values of rank ``k − 1`` and ``k`` of ``errors`` (no NaN), or None.

    Exact selection in a few cheap passes: a strided sample of about ``_SAMPLE`` values,
    sorted, gives two values ``lo ≤ hi`` that bracket rank ``k`` with a margin of six
    standard deviations of a sample's rank (``3 √m`` sample ranks each side); one pass
    counts the values below ``lo`` and gathers those in ``[lo, hi]`` (a few % of them),
    and a partition of those gives the two ranks — when both lie inside the bracket,
    which the counts prove. Otherwise (a sample unlike the data: a pattern of the
    stride's period) None, and the caller partitions everything. Ties are no exception:
    values equal to ``lo`` or ``hi`` are gathered, and a rank is a rank.
    """
    n = errors.size
    step = max(1, n // _SAMPLE)
    sample = np.sort(errors[::step])
    m = sample.size
    at, margin = k * m // n, 3 * math.isqrt(m) + 1
    lo, hi = sample[max(0, at - margin)], sample[min(m - 1, at + margin)]
    below = errors < lo
    inside = errors <= hi
    np.logical_xor(inside, below, out=inside)  # lo ≤ e ≤ hi (below implies e ≤ hi)
    count = int(np.count_nonzero(below))
    gathered = errors[inside]
    rank = k - count
    if rank < 1 or rank >= gathered.size:  # rank k − 1 or k outside the bracket
        return None
    part = np.partition(gathered, rank)
    return part[:rank].max(), part[rank]


def _check_threshold(threshold_deg: Any) -> float:
    t = check_finite("threshold_deg", threshold_deg)
    if not 0.0 < t <= 180.0:
        raise InvalidInputError(f"threshold_deg must lie in (0, 180] degrees; got {t:g}")
    return t


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True)
class FieldErrors:
    """Errors of one predicted field against its ground truth (see ``field_errors``).

    Attributes
    ----------
    up_mean_deg, up_median_deg : float
        Mean and median up-vector angle error over the selected pixels, degrees.
    up_within : float
        Fraction in ``[0, 1]`` of the selected pixels whose up error is strictly below
        ``threshold_deg``.
    latitude_mean_deg, latitude_median_deg, latitude_within : float
        The same for the latitude error.
    pixel_count : int
        Number of selected pixels (valid in both fields and inside the mask).
    threshold_deg : float
        The threshold of ``up_within`` and ``latitude_within``, degrees.
    up_errors, latitude_errors : ndarray, shape (pixel_count,)
        The per-pixel errors in radians (float64, read-only), kept so that
        [`aggregate`][pfields.metrics.summaries.aggregate] can pool pixels. They take no part in
        ``==``.
    """

    up_mean_deg: float
    up_median_deg: float
    up_within: float
    latitude_mean_deg: float
    latitude_median_deg: float
    latitude_within: float
    pixel_count: int
    threshold_deg: float
    up_errors: NDArray[np.float64] = dataclasses.field(repr=False, compare=False)
    latitude_errors: NDArray[np.float64] = dataclasses.field(repr=False, compare=False)

    def as_dict(self) -> dict[str, float | int]:
        """The summary numbers (not the per-pixel arrays) as plain Python values."""
        return {k: getattr(self, k) for k in (*_SUMMARY_KEYS, "pixel_count", "threshold_deg")}


_SUMMARY_KEYS = (
    "up_mean_deg",
    "up_median_deg",
    "up_within",
    "latitude_mean_deg",
    "latitude_median_deg",
    "latitude_within",
)


@overload
def field_errors(
    pred: PerspectiveField,
    gt: PerspectiveField,
    *,
    mask: ArrayLike | None = ...,
    threshold_deg: float = ...,
    per_item: Literal[False] = ...,
) -> FieldErrors: ...


@overload
def field_errors(
    pred: PerspectiveField,
    gt: PerspectiveField,
    *,
    mask: ArrayLike | None = ...,
    threshold_deg: float = ...,
    per_item: Literal[True],
) -> list[FieldErrors]: ...


def field_errors(
    pred: PerspectiveField,
    gt: PerspectiveField,
    *,
    mask: ArrayLike | None = None,
    threshold_deg: float = 5,
    per_item: bool = False,
) -> FieldErrors | list[FieldErrors]:
    """Up and latitude errors of a predicted field: mean, median, fraction below a threshold.

    Parameters
    ----------
    pred, gt : PerspectiveField
        Prediction and ground truth, the same shape ``(...)`` (usually ``(H, W)``), of
        one array library and device (fields of another library than NumPy are read
        from their host copies).
    mask : array_like of bool, shape (...), optional
        Evaluate only these pixels.
    threshold_deg : float, optional
        Threshold of the ``*_within`` fractions in degrees (the paper's "% < 5°").
    per_item : bool, optional
        ``False`` (default): one summary of every selected pixel (a batch ``(B, H, W)``
        pools its pixels). ``True``: a list of ``B`` summaries, one per item of the first
        axis (``field_errors(pred[i], gt[i], mask=mask[i])``), ready for
        [`aggregate`][pfields.metrics.summaries.aggregate].

    Returns
    -------
    FieldErrors or list of FieldErrors
        Summary numbers in degrees plus the per-pixel errors (radians) over the pixels
        valid in both fields and inside ``mask``; one per item with ``per_item=True``.

    Raises
    ------
    InvalidInputError
        When no pixel is selected (with ``per_item``, in any item: the message names
        it), the shapes differ, or the threshold is not in ``(0, 180]``.

    Examples
    --------
    >>> import pfields as pf
    >>> gt = pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60))
    >>> pred = pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=2))
    >>> e = pf.field_errors(pred, gt)
    >>> round(e.latitude_within, 3), e.pixel_count
    (1.0, 3072)
    """
    fa, fb = check_pair(pred, gt, ("pred", "gt"))
    threshold = _check_threshold(threshold_deg)
    fa, fb = fa.to_numpy(), fb.to_numpy()
    if check_bool("per_item", per_item):

        def one(a: PerspectiveField, b: PerspectiveField, m: ArrayLike | None) -> FieldErrors:
            return _field_errors(a, b, m, threshold)

        return over_items(one, fa, fb, mask)
    return _field_errors(fa, fb, mask, threshold)


def image_errors(
    pred: PerspectiveField,
    gt: PerspectiveField,
    mask: ArrayLike | None,
    threshold_deg: float,
    compiled: bool,
) -> FieldErrors:
    """``field_errors(pred, gt, mask=mask, threshold_deg=threshold_deg)`` of two fields.

    For ``pfields.evaluation``, which decides per job whether the compiled kernel repays
    its load: ``compiled=False`` computes the per-pixel errors by NumPy's passes even on
    a grid that would take the kernel. The same numbers either way (the same bits).
    """
    fa, fb = check_pair(pred, gt, ("pred", "gt"))
    threshold = _check_threshold(threshold_deg)
    return _field_errors(fa.to_numpy(), fb.to_numpy(), mask, threshold, compiled)


def _field_errors(
    fa: PerspectiveField,
    fb: PerspectiveField,
    mask: ArrayLike | None,
    threshold: float,
    compiled: bool = True,
) -> FieldErrors:
    sel = selection(fa, fb, mask)
    up, latitude = selected_errors(fa, fb, sel, compiled)
    t = math.radians(threshold)
    u = _summary_deg(up, t)
    la = _summary_deg(latitude, t)
    return FieldErrors(*u, *la, int(up.size), threshold, _readonly(up), _readonly(latitude))


# -- over a data set ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ErrorSummary:
    """Errors over a set of images (see [`aggregate`][pfields.metrics.summaries.aggregate]).

    Attributes
    ----------
    up_mean_deg, up_median_deg, up_within, latitude_mean_deg, latitude_median_deg, \
latitude_within : float
        The six numbers of the paper's table; what each one aggregates depends on
        ``protocol`` (see [`aggregate`][pfields.metrics.summaries.aggregate]). Fractions are in
        ``[0, 1]``.
    images : int
        Number of images aggregated.
    pixel_count : int
        Total number of pixels over those images.
    threshold_deg : float
        Threshold of the ``*_within`` fractions, degrees.
    protocol : str
        ``"paper"``, ``"pooled"`` or ``"evaluator"``.
    """

    up_mean_deg: float
    up_median_deg: float
    up_within: float
    latitude_mean_deg: float
    latitude_median_deg: float
    latitude_within: float
    images: int
    pixel_count: int
    threshold_deg: float
    protocol: str

    def as_dict(self) -> dict[str, float | int | str]:
        """Every attribute as a plain Python value (JSON-ready)."""
        return dataclasses.asdict(self)


def aggregate(errors: Sequence[FieldErrors], protocol: Protocol = "paper") -> ErrorSummary:
    """Combine per-image errors into the six numbers of the paper's table.

    Parameters
    ----------
    errors : sequence of FieldErrors
        One entry per image, all with the same ``threshold_deg``.
    protocol : {"paper", "pooled", "evaluator"}, optional
        How images are combined:

        ``"paper"``
            ``*_mean_deg`` is the **median over images of the per-image means**,
            ``*_median_deg`` the median of the per-image medians and ``*_within`` the
            mean of the per-image fractions. Every image counts once, whatever its size.
        ``"pooled"``
            All pixels of all images together: the mean, median and fraction of the
            concatenated per-pixel errors. Large images weigh more.
        ``"evaluator"``
            What the training-time evaluators of the official code
            (``GravityEvaluator``/``LatitudeEvaluator.evaluate`` in
            ``perspective2d/evaluation``) print: ``*_mean_deg`` the mean of the per-image
            means, ``*_median_deg`` the median of the per-image means, ``*_within`` the
            mean of the per-image fractions (those evaluators report no fraction).

    Returns
    -------
    ErrorSummary

    Raises
    ------
    InvalidInputError
        For an empty sequence, mixed thresholds or an unknown protocol.

    Notes
    -----
    The protocols differ whenever images differ in size or in how their errors are
    spread; the median-based ``"paper"`` numbers are robust to a few failed images.
    """
    if not is_choice(protocol, _PROTOCOLS):
        raise InvalidInputError(f"protocol must be one of {_PROTOCOLS}; got {protocol!r}")
    if isinstance(errors, FieldErrors | str) or not isinstance(errors, Sequence):
        raise InvalidTypeError(
            f"errors must be a sequence of FieldErrors; got {type(errors).__name__}"
        )
    items = list(errors)
    if not items:
        raise InvalidInputError("errors must hold at least one FieldErrors; got none")
    for i, item in enumerate(items):
        if not isinstance(item, FieldErrors):
            raise InvalidTypeError(
                f"errors[{i}] must be a FieldErrors (from field_errors); got {type(item).__name__}"
            )
    thresholds = sorted({item.threshold_deg for item in items})
    if len(thresholds) > 1:
        raise InvalidInputError(
            f"all errors must share one threshold_deg to be aggregated; got {thresholds}"
        )
    threshold = thresholds[0]
    pixels = sum(item.pixel_count for item in items)

    def column(name: str) -> NDArray[np.float64]:
        return np.array([getattr(item, name) for item in items], dtype=np.float64)

    values: list[float] = []
    if protocol == "pooled":
        t = math.radians(threshold)
        for attr in ("up_errors", "latitude_errors"):
            pooled = np.concatenate([getattr(item, attr) for item in items])
            values.extend(_summary_deg(pooled, t))
    else:
        centre = np.median if protocol == "paper" else np.mean
        for prefix in ("up", "latitude"):
            means = column(f"{prefix}_mean_deg")
            medians = means if protocol == "evaluator" else column(f"{prefix}_median_deg")
            values.extend(
                (
                    float(centre(means)),
                    float(np.median(medians)),
                    float(np.mean(column(f"{prefix}_within"))),
                )
            )
    keys = _SUMMARY_KEYS
    return ErrorSummary(
        **dict(zip(keys, values, strict=True)),
        images=len(items),
        pixel_count=pixels,
        threshold_deg=threshold,
        protocol=protocol,
    )
