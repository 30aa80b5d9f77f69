"""Metrics on Perspective Fields and cameras, and the paper's evaluation protocol.

Per pixel (:mod:`~pfields.metrics.per_pixel`; radians, NaN where either field is invalid):

- :func:`up_error`: the angle between two up vectors, ``atan2(|a × b|, a · b)``;
- :func:`latitude_error`: ``|φa − φb|``;
- :func:`pfd`: the Perspective Field Discrepancy ``λ·up_error + (1 − λ)·latitude_error``;
- :func:`apfd`: its mean (paper Eq. 3).

Per image and over a data set (:mod:`~pfields.metrics.summaries`): :func:`field_errors`
(mean, median and fraction below a threshold of both errors, in degrees) and
:func:`aggregate`, with the paper's protocol, the official evaluators' or all pixels
pooled. For cameras (:mod:`~pfields.metrics.cameras`): :func:`camera_errors`.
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
