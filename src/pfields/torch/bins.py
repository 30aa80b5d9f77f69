"""Classification bins of the official PerspectiveFields heads (up: 72 + 1, latitude: 180).

Up vectors (pixel axes, x right, y down) are binned by their angle
``α = (atan2(uy, ux) in degrees + 180) mod 360`` into ``bin = round(α / 5) mod 72``; a zero
(or non-finite) vector is the invalid class ``72``. Decoding maps bin ``k`` to the angle
``5k − 180`` degrees and the vector ``(cos, sin)``; the invalid class decodes to ``(0, 0)``.

Latitudes are binned on the boundaries ``−89°, −88°, …, 89°``: bin ``k`` holds
``(k − 90, k − 89]`` degrees (a value on a boundary goes to the lower bin, as
``torch.bucketize``), its centre is ``k − 89.5``. A NaN latitude is ``LATITUDE_IGNORE``.

Soft decoding takes the expectation over the bins instead of the arg-max: for up, the mean
of the unit vectors of the 72 angle bins weighted by their probabilities (renormalised
without the invalid class), normalised; for latitude, the probability-weighted mean of the
bin centres. It is smoother than the arg-max (no 5° / 1° quantisation) but biased toward
the middle when the distribution is wide.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "LATITUDE_BINS",
    "LATITUDE_IGNORE",
    "UP_BINS",
    "UP_INVALID",
    "decode_latitude_bins",
    "decode_latitude_logits",
    "decode_up_bins",
    "decode_up_logits",
    "encode_latitude_bins",
    "encode_up_bins",
]

#: Number of angle bins of the up head (5° each); class ``UP_BINS`` is "invalid".
UP_BINS = 72
#: The invalid up class (zero vector), ignored by the loss.
UP_INVALID = 72
#: Number of latitude bins (1° each).
LATITUDE_BINS = 180
#: Label of a pixel without latitude (ignored by the loss), as the official config.
LATITUDE_IGNORE = -1

_UP_STEP_DEG = 360.0 / UP_BINS
_LAT_STEP_DEG = 180.0 / LATITUDE_BINS


def _tensor(name: str, value: object) -> Tensor:
    if not isinstance(value, Tensor):
        raise InvalidTypeError(f"{name} must be a torch.Tensor; got {type(value).__name__}")
    return value


def encode_up_bins(up: Tensor) -> Tensor:
    """Up vectors to class indices of the official up head.

    Parameters
    ----------
    up : Tensor, shape (..., 2)
        Up vectors in pixel axes (need not be unit). Zero or non-finite vectors are invalid.

    Returns
    -------
    Tensor of int64, shape (...)
        ``round(((atan2(uy, ux) in degrees + 180) mod 360) / 5) mod 72``, or
        ``UP_INVALID`` (72).
    """
    up = _tensor("up", up)
    if up.ndim == 0 or up.shape[-1] != 2:
        raise InvalidInputError(f"up must have shape (..., 2); got {tuple(up.shape)}")
    if not up.is_floating_point():
        up = up.to(torch.float64)
    ux, uy = up[..., 0], up[..., 1]
    angle = torch.remainder(torch.rad2deg(torch.atan2(uy, ux)) + 180.0, 360.0)
    bins = torch.remainder(torch.round(angle / _UP_STEP_DEG), UP_BINS).to(torch.int64)
    invalid = ((ux == 0) & (uy == 0)) | ~torch.isfinite(up).all(dim=-1)
    return torch.where(invalid, torch.full_like(bins, UP_INVALID), bins)


def _check_classes(name: str, bins: Tensor, high: int, ignore: int | None = None) -> Tensor:
    bins = _tensor(name, bins)
    if bins.is_floating_point() or bins.is_complex() or bins.dtype == torch.bool:
        raise InvalidTypeError(f"{name} must be an integer tensor; got {bins.dtype}")
    ok = (bins >= 0) & (bins <= high)
    if ignore is not None:
        ok |= bins == ignore
    if not bool(ok.all()):
        bad = bins[~ok]
        raise InvalidInputError(
            f"{name} must hold classes in [0, {high}]; got values from {int(bad.min())} "
            f"to {int(bad.max())}"
        )
    return bins.to(torch.int64)


def decode_up_bins(bins: Tensor, *, dtype: torch.dtype = torch.float32) -> Tensor:
    """Class indices of the up head to unit vectors.

    Parameters
    ----------
    bins : Tensor of int, shape (...)
        Classes in ``[0, 72]``.
    dtype : torch.dtype, optional
        Output float type.

    Returns
    -------
    Tensor, shape (..., 2)
        ``(cos θ, sin θ)`` with ``θ = 5k − 180`` degrees; ``(0, 0)`` for class 72.
    """
    bins = _check_classes("bins", bins, UP_INVALID)
    theta = torch.deg2rad(bins.to(dtype) * _UP_STEP_DEG - 180.0)
    up = torch.stack([torch.cos(theta), torch.sin(theta)], dim=-1)
    return torch.where((bins == UP_INVALID)[..., None], torch.zeros_like(up), up)


def _bin_vectors(dtype: torch.dtype, device: torch.device) -> Tensor:
    k = torch.arange(UP_BINS, dtype=dtype, device=device)
    theta = torch.deg2rad(k * _UP_STEP_DEG - 180.0)
    return torch.stack([torch.cos(theta), torch.sin(theta)], dim=-1)  # (72, 2)


def decode_up_logits(logits: Tensor, *, soft: bool = False) -> tuple[Tensor, Tensor]:
    """Logits of the up head to up vectors and a confidence.

    Parameters
    ----------
    logits : Tensor, shape (B, 73, H, W)
        Raw scores of the 72 angle bins and the invalid class.
    soft : bool, optional
        ``False`` (default, as the official code): the vector of the arg-max bin.
        ``True``: the normalised expectation of the bin vectors over the 72 angle
        probabilities (renormalised without the invalid class).

    Returns
    -------
    up : Tensor, shape (B, H, W, 2)
        Unit vectors, or ``(0, 0)`` where the arg-max is the invalid class.
    confidence : Tensor, shape (B, H, W)
        The arg-max probability (softmax over the 73 classes), in ``[0, 1]``.
    """
    logits = _tensor("logits", logits)
    if logits.ndim != 4 or logits.shape[1] != UP_BINS + 1:
        raise InvalidInputError(
            f"logits must have shape (B, {UP_BINS + 1}, H, W); got {tuple(logits.shape)}"
        )
    prob = torch.softmax(logits, dim=1)
    confidence, best = prob.max(dim=1)
    if not soft:
        return decode_up_bins(best, dtype=logits.dtype), confidence
    angle_prob = prob[:, :UP_BINS].movedim(1, -1)  # (B, H, W, 72)
    mean = angle_prob @ _bin_vectors(logits.dtype, logits.device)
    norm = torch.linalg.vector_norm(mean, dim=-1, keepdim=True).clamp_min(
        torch.finfo(logits.dtype).tiny
    )
    up = mean / norm
    up = torch.where((best == UP_INVALID)[..., None], torch.zeros_like(up), up)
    return up, confidence


def _latitude_boundaries(dtype: torch.dtype, device: torch.device) -> Tensor:
    # −89, −88, …, 89 degrees (exact integers in every float type)
    return torch.arange(1, LATITUDE_BINS, dtype=dtype, device=device) * _LAT_STEP_DEG - 90.0


def encode_latitude_bins(latitude: Tensor) -> Tensor:
    """Latitudes (radians) to the 180 one-degree classes of the official latitude head.

    Parameters
    ----------
    latitude : Tensor, shape (...)
        Radians in ``[-π/2, π/2]``; NaN marks pixels without a latitude.

    Returns
    -------
    Tensor of int64, shape (...)
        ``k`` such that ``k − 90 < φ_deg ≤ k − 89`` (``torch.bucketize`` on the boundaries
        ``−89 … 89``), clamped to ``[0, 179]``; ``LATITUDE_IGNORE`` (−1) for NaN.
    """
    latitude = _tensor("latitude", latitude)
    if not latitude.is_floating_point():
        latitude = latitude.to(torch.float64)
    degrees = torch.rad2deg(latitude)
    bins = torch.bucketize(degrees, _latitude_boundaries(degrees.dtype, degrees.device))
    return torch.where(torch.isnan(latitude), torch.full_like(bins, LATITUDE_IGNORE), bins)


def decode_latitude_bins(bins: Tensor, *, dtype: torch.dtype = torch.float32) -> Tensor:
    """Latitude classes to the bin centres, in radians.

    Parameters
    ----------
    bins : Tensor of int, shape (...)
        Classes in ``[0, 179]``; ``LATITUDE_IGNORE`` decodes to NaN.
    dtype : torch.dtype, optional
        Output float type.

    Returns
    -------
    Tensor, shape (...)
        ``radians(k − 89.5)``.
    """
    bins = _check_classes("bins", bins, LATITUDE_BINS - 1, LATITUDE_IGNORE)
    centres = torch.deg2rad((bins.to(dtype) + 0.5) * _LAT_STEP_DEG - 90.0)
    return torch.where(bins == LATITUDE_IGNORE, torch.full_like(centres, math.nan), centres)


def decode_latitude_logits(logits: Tensor, *, soft: bool = False) -> tuple[Tensor, Tensor]:
    """Logits of the latitude head to latitudes (radians) and a confidence.

    Parameters
    ----------
    logits : Tensor, shape (B, 180, H, W)
        Raw scores of the one-degree bins.
    soft : bool, optional
        ``False`` (default, as the official code): the centre of the arg-max bin. ``True``:
        the probability-weighted mean of the bin centres.

    Returns
    -------
    latitude : Tensor, shape (B, H, W)
        Radians.
    confidence : Tensor, shape (B, H, W)
        The arg-max probability, in ``[0, 1]``.
    """
    logits = _tensor("logits", logits)
    if logits.ndim != 4 or logits.shape[1] != LATITUDE_BINS:
        raise InvalidInputError(
            f"logits must have shape (B, {LATITUDE_BINS}, H, W); got {tuple(logits.shape)}"
        )
    prob = torch.softmax(logits, dim=1)
    confidence, best = prob.max(dim=1)
    if not soft:
        return decode_latitude_bins(best, dtype=logits.dtype), confidence
    k = torch.arange(LATITUDE_BINS, dtype=logits.dtype, device=logits.device)
    centres = torch.deg2rad((k + 0.5) * _LAT_STEP_DEG - 90.0)
    latitude = (prob.movedim(1, -1) * centres).sum(-1)
    return latitude, confidence
