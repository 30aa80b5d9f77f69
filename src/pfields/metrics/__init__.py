"""Metrics on Perspective Fields and cameras, and the paper's evaluation protocol.

Per pixel (``per_pixel``; radians, NaN where either field is invalid):

- [`up_error`][pfields.metrics.up_error]: the angle between two up vectors,
  ``atan2(|a × b|, a · b)``;
- [`latitude_error`][pfields.metrics.latitude_error]: ``|φa − φb|``;
- [`pfd`][pfields.metrics.pfd]: the Perspective Field Discrepancy
  ``λ·up_error + (1 − λ)·latitude_error``;
- [`apfd`][pfields.metrics.apfd]: its mean (paper Eq. 3).

Per image and over a data set (``summaries``): [`field_errors`][pfields.metrics.field_errors]
(mean, median and fraction below a threshold of both errors, in degrees) and
[`aggregate`][pfields.metrics.aggregate], with the paper's protocol, the official evaluators' or all
pixels
pooled. For cameras ([`cameras`][pfields.cameras]):
[`camera_errors`][pfields.metrics.camera_errors].
"""

from __future__ import annotations

from .cameras import CameraErrors, camera_errors
from .per_pixel import apfd, latitude_error, pfd, up_error
from .summaries import ErrorSummary, FieldErrors, Protocol, aggregate, field_errors

__all__ = [
    "CameraErrors",
    "ErrorSummary",
    "FieldErrors",
    "Protocol",
    "aggregate",
    "apfd",
    "camera_errors",
    "field_errors",
    "latitude_error",
    "pfd",
    "up_error",
]
