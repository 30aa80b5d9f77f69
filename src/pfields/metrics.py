"""Metrics on Perspective Fields and cameras, and the paper's evaluation protocol.

Per pixel (radians, NaN where either field is invalid):

- :func:`up_error`: the angle between two up vectors, ``atan2(|a × b|, a · b)``;
- :func:`latitude_error`: ``|φa − φb|``;
- :func:`pfd`: the Perspective Field Discrepancy ``λ·up_error + (1 − λ)·latitude_error``.

Per image: :func:`apfd` (the mean PFD, paper Eq. 3) and :func:`field_errors` (mean, median
and fraction below a threshold of both errors, in degrees). Over a data set:
:func:`aggregate`, with the paper's protocol, the official evaluators' or all pixels
pooled. For cameras: :func:`camera_errors` and :func:`general_vfov`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import check_finite
from .cameras import Camera
from .errors import InvalidInputError, InvalidTypeError
from .fields import PerspectiveField

__all__ = [
    "CameraErrors",
    "ErrorSummary",
    "FieldErrors",
    "aggregate",
    "apfd",
    "camera_errors",
    "field_errors",
    "general_vfov",
    "latitude_error",
    "pfd",
    "up_error",
]

FloatArray = NDArray[np.floating[Any]]
Protocol = Literal["paper", "pooled", "evaluator"]
_PROTOCOLS = ("paper", "pooled", "evaluator")


# -- per pixel ----------------------------------------------------------------------------


def _check_field(name: str, value: object) -> PerspectiveField:
    if not isinstance(value, PerspectiveField):
        raise InvalidTypeError(
            f"{name} must be a PerspectiveField; got {type(value).__name__}"
            " — build one with pfields.PerspectiveField(up, latitude)"
        )
    return value


def _check_pair(
    a: object, b: object, names: tuple[str, str] = ("a", "b")
) -> tuple[PerspectiveField, PerspectiveField]:
    fa, fb = _check_field(names[0], a), _check_field(names[1], b)
    if fa.shape != fb.shape:
        raise InvalidInputError(
            f"{names[0]} and {names[1]} must have the same shape; got {fa.shape} and {fb.shape}"
        )
    return fa, fb


def _up_angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Unsigned angle between 2-vectors ``(..., 2)``, radians in ``[0, π]``."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    out: FloatArray = np.arctan2(np.abs(cross), dot)
    return out


def _common_dtype(a: PerspectiveField, b: PerspectiveField) -> np.dtype[Any]:
    return np.result_type(a.dtype, b.dtype)


def up_error(a: PerspectiveField, b: PerspectiveField) -> FloatArray:
    """Angle between the up vectors of two fields, per pixel.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.

    Returns
    -------
    error : ndarray, shape (...)
        Radians in ``[0, π]``; NaN where either field is invalid. The dtype is the
        common float type of the two fields.

    Notes
    -----
    ``atan2(|a × b|, a · b)`` is accurate for every angle, unlike ``acos(a · b)``, which
    loses half the digits near 0 and π.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> a = pf.PerspectiveField([[0.0, -1.0]], [0.0])
    >>> b = pf.PerspectiveField([[1.0, -1.0]], [0.0])
    >>> float(np.degrees(pf.up_error(a, b))[0])
    45.0
    """
    fa, fb = _check_pair(a, b)
    dt = _common_dtype(fa, fb)
    return _up_angle(fa.up.astype(dt, copy=False), fb.up.astype(dt, copy=False))


def latitude_error(a: PerspectiveField, b: PerspectiveField) -> FloatArray:
    """Absolute difference of the latitudes of two fields, per pixel.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.

    Returns
    -------
    error : ndarray, shape (...)
        ``|φa − φb|`` in radians, in ``[0, π]``; NaN where either field is invalid.

    Notes
    -----
    Latitudes lie in ``[−π/2, π/2]``, so their difference never wraps and the plain
    difference is the exact angle between the two elevations.
    """
    fa, fb = _check_pair(a, b)
    dt = _common_dtype(fa, fb)
    out: FloatArray = np.abs(fa.latitude.astype(dt, copy=False) - fb.latitude.astype(dt))
    return out


def _check_weight(weight: Any) -> float:
    w = check_finite("weight", weight)
    if not 0.0 <= w <= 1.0:
        raise InvalidInputError(f"weight must lie in [0, 1]; got {w:g}")
    return w


def pfd(a: PerspectiveField, b: PerspectiveField, weight: float = 0.5) -> FloatArray:
    """Perspective Field Discrepancy per pixel (paper Eq. 3 before the mean).

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.
    weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up error (the latitude error gets
        ``1 − λ``). The paper uses 0.5.

    Returns
    -------
    discrepancy : ndarray, shape (...)
        ``λ·up_error + (1 − λ)·latitude_error`` in radians; NaN where either field is
        invalid.
    """
    w = _check_weight(weight)
    up = up_error(a, b)
    latitude = latitude_error(a, b)
    out: FloatArray = w * up + (1.0 - w) * latitude
    return out.astype(up.dtype, copy=False)


def _selection(
    a: PerspectiveField, b: PerspectiveField, mask: ArrayLike | None
) -> NDArray[np.bool_]:
    """Pixels valid in both fields and inside ``mask``; raises when there are none."""
    both = a.valid & b.valid
    if mask is not None:
        m = np.asarray(mask)
        if m.dtype != np.bool_:
            raise InvalidTypeError(
                f"mask must be a bool array; got dtype {m.dtype} — use mask != 0 for a 0/1 image"
            )
        if m.shape != a.shape:
            raise InvalidInputError(f"mask must have the fields' shape {a.shape}; got {m.shape}")
        both = both & m
    if not both.any():
        where = "" if mask is None else " and inside mask"
        raise InvalidInputError(
            f"no pixel is valid in both fields{where} ({a.valid.sum()} valid in the first, "
            f"{b.valid.sum()} in the second, of {a.valid.size}); the error is undefined"
        )
    return both


def _selected_errors(
    a: PerspectiveField, b: PerspectiveField, selection: NDArray[np.bool_]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Up and latitude errors (float64, radians) of the selected pixels, flattened."""
    # Errors over the whole grid, then one 1-D selection: indexing (H, W, 2) with an
    # (H, W) mask first would copy three times as much, slowly.
    up: NDArray[np.float64] = np.asarray(
        _up_angle(a.up.astype(np.float64, copy=False), b.up.astype(np.float64, copy=False)),
        dtype=np.float64,
    )
    latitude: NDArray[np.float64] = np.abs(
        a.latitude.astype(np.float64, copy=False) - b.latitude.astype(np.float64, copy=False)
    )
    if selection.all():
        return up.reshape(-1), latitude.reshape(-1)
    flat = selection.reshape(-1)
    return up.reshape(-1)[flat], latitude.reshape(-1)[flat]


def apfd(
    a: PerspectiveField,
    b: PerspectiveField,
    *,
    mask: ArrayLike | None = None,
    weight: float = 0.5,
) -> float:
    """Average Perspective Field Discrepancy (paper Eq. 3), radians.

    Parameters
    ----------
    a, b : PerspectiveField
        Fields of the same shape ``(...)``.
    mask : array_like of bool, shape (...), optional
        Restrict the mean to these pixels (e.g. an object's mask).
    weight : float, optional
        ``λ``, the weight of the up error; default 0.5 as in the paper.

    Returns
    -------
    float
        The mean of :func:`pfd` over the pixels valid in both fields and inside
        ``mask``, in radians (computed in float64).

    Raises
    ------
    InvalidInputError
        When no pixel is selected (the mean would be NaN), or for a bad weight or mask.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023,
    Eq. 3.
    """
    fa, fb = _check_pair(a, b)
    w = _check_weight(weight)
    sel = _selection(fa, fb, mask)
    up, latitude = _selected_errors(fa, fb, sel)
    return float(np.mean(w * up + (1.0 - w) * latitude))


# -- per image ----------------------------------------------------------------------------


def _summary_deg(errors: NDArray[np.float64], threshold: float) -> tuple[float, float, float]:
    """Mean and median in degrees and the fraction strictly below ``threshold`` radians."""
    return (
        math.degrees(float(np.mean(errors))),
        math.degrees(float(np.median(errors))),
        float(np.count_nonzero(errors < threshold)) / errors.size,
    )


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
    """Errors of one predicted field against its ground truth (see :func:`field_errors`).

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
        :func:`aggregate` can pool pixels. They take no part in ``==``.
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


def field_errors(
    pred: PerspectiveField,
    gt: PerspectiveField,
    *,
    mask: ArrayLike | None = None,
    threshold_deg: float = 5,
) -> FieldErrors:
    """Up and latitude errors of a predicted field: mean, median, fraction below a threshold.

    Parameters
    ----------
    pred, gt : PerspectiveField
        Prediction and ground truth, the same shape ``(...)`` (usually ``(H, W)``).
    mask : array_like of bool, shape (...), optional
        Evaluate only these pixels.
    threshold_deg : float, optional
        Threshold of the ``*_within`` fractions in degrees (the paper's "% < 5°").

    Returns
    -------
    FieldErrors
        Summary numbers in degrees plus the per-pixel errors (radians) over the pixels
        valid in both fields and inside ``mask``.

    Raises
    ------
    InvalidInputError
        When no pixel is selected, the shapes differ, or the threshold is not in
        ``(0, 180]``.

    Examples
    --------
    >>> import pfields as pf
    >>> gt = pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60))
    >>> pred = pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=2))
    >>> e = pf.field_errors(pred, gt)
    >>> round(e.latitude_within, 3), e.pixel_count
    (1.0, 3072)
    """
    fa, fb = _check_pair(pred, gt, ("pred", "gt"))
    threshold = _check_threshold(threshold_deg)
    sel = _selection(fa, fb, mask)
    up, latitude = _selected_errors(fa, fb, sel)
    t = math.radians(threshold)
    u = _summary_deg(up, t)
    la = _summary_deg(latitude, t)
    return FieldErrors(*u, *la, int(up.size), threshold, _readonly(up), _readonly(latitude))


# -- over a data set ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ErrorSummary:
    """Errors over a set of images (see :func:`aggregate`).

    Attributes
    ----------
    up_mean_deg, up_median_deg, up_within, latitude_mean_deg, latitude_median_deg, \
latitude_within : float
        The six numbers of the paper's table; what each one aggregates depends on
        ``protocol`` (see :func:`aggregate`). Fractions are in ``[0, 1]``.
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
    if protocol not in _PROTOCOLS:
        raise InvalidInputError(f"protocol must be one of {_PROTOCOLS}; got {protocol!r}")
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


# -- cameras ------------------------------------------------------------------------------


def _check_camera(name: str, camera: object) -> Camera:
    if not isinstance(camera, Camera):
        raise InvalidTypeError(f"{name} must be a pfields camera; got {type(camera).__name__}")
    return camera


def general_vfov(camera: Camera) -> float:
    """General vertical field of view FoV* of any camera, radians.

    Parameters
    ----------
    camera : Camera
        Any pfields camera model, including :class:`~pfields.Warped`.

    Returns
    -------
    float
        The angle in ``[0, π]`` between the viewing rays through the midpoints of the top
        and bottom image edges, ``(W/2, 0)`` and ``(W/2, H)``.

    Raises
    ------
    InvalidInputError
        When the camera cannot unproject one of the two edge midpoints (e.g. a fisheye
        whose image circle does not reach the top or bottom edge).

    Notes
    -----
    For a centred pinhole it equals the vfov ``2·atan(H / (2 fy))``; for a shifted
    principal point it is the PerspectiveFields "general vfov". The angle is
    ``atan2(‖r1 × r2‖, r1 · r2)``, exact for every angle.

    Examples
    --------
    >>> import math, pfields as pf
    >>> round(math.degrees(pf.general_vfov(pf.Pinhole.from_degrees(64, 48, vfov_deg=60))), 9)
    60.0
    """
    cam = _check_camera("camera", camera)
    xy = np.array([[cam.width / 2.0, 0.0], [cam.width / 2.0, float(cam.height)]])
    with np.errstate(all="ignore"):
        rays, valid = cam._unproject(xy)
    valid = valid & np.isfinite(rays).all(axis=-1)
    if not valid.all():
        which = " and ".join(
            n for n, ok in zip(("top (W/2, 0)", "bottom (W/2, H)"), valid, strict=True) if not ok
        )
        raise InvalidInputError(
            f"general_vfov is undefined for this {type(cam).__name__}: it cannot unproject "
            f"the {which} edge midpoint"
        )
    r1, r2 = rays[0], rays[1]
    return float(math.atan2(float(np.linalg.norm(np.cross(r1, r2))), float(r1 @ r2)))


@dataclasses.dataclass(frozen=True)
class CameraErrors:
    """Absolute errors of a predicted camera (see :func:`camera_errors`).

    Attributes
    ----------
    roll_deg, pitch_deg : float
        ``|Δroll|`` and ``|Δpitch|`` on the circle, degrees in ``[0, 180]``.
    general_vfov_deg : float
        ``|ΔFoV*|`` (:func:`general_vfov`), degrees.
    cx_rel, cy_rel : float
        ``|Δ(cx / W)|`` and ``|Δ(cy / H)|``: principal point error relative to the image
        width and height.
    """

    roll_deg: float
    pitch_deg: float
    general_vfov_deg: float
    cx_rel: float
    cy_rel: float

    def as_dict(self) -> dict[str, float]:
        """Every attribute as a plain Python float."""
        return dataclasses.asdict(self)


def _principal_point(camera: Camera, name: str) -> tuple[float, float]:
    with np.errstate(all="ignore"):
        xy, valid = camera._project(np.array([0.0, 0.0, 1.0]))
    if not (bool(valid) and np.isfinite(xy).all()):
        raise InvalidInputError(
            f"{name} has no principal point: its optical axis does not project into the image plane"
        )
    return float(xy[0]), float(xy[1])


def _circle(d: float) -> float:
    return abs(math.atan2(math.sin(d), math.cos(d)))


def camera_errors(pred: Camera, gt: Camera) -> CameraErrors:
    """Errors of a predicted camera: roll, pitch, general vfov and principal point.

    Parameters
    ----------
    pred, gt : Camera
        Any pfields cameras (they may differ in model and size).

    Returns
    -------
    CameraErrors
        Angles in degrees, principal point relative to each camera's own width and
        height.

    Raises
    ------
    InvalidInputError
        When :func:`general_vfov` or the principal point is undefined for a camera.

    Notes
    -----
    The principal point of any model is the image of the optical axis, the projection
    of the ray ``(0, 0, 1)`` (for :class:`~pfields.Warped`, the homography applied to the
    base camera's principal point). Roll is meaningless at pitch ±90°; its error is
    reported as computed. The official ``ParamEvaluator`` takes ``|Δroll|`` without
    wrapping; the two agree whenever the raw difference is below 180°.
    """
    p = _check_camera("pred", pred)
    g = _check_camera("gt", gt)
    pcx, pcy = _principal_point(p, "pred")
    gcx, gcy = _principal_point(g, "gt")
    return CameraErrors(
        roll_deg=math.degrees(_circle(p.roll - g.roll)),
        pitch_deg=math.degrees(_circle(p.pitch - g.pitch)),
        general_vfov_deg=math.degrees(abs(general_vfov(p) - general_vfov(g))),
        cx_rel=abs(pcx / p.width - gcx / g.width),
        cy_rel=abs(pcy / p.height - gcy / g.height),
    )
