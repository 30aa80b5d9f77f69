"""Shared pieces of the calibration tests."""

from __future__ import annotations

from typing import Any

import pfields as pf
from pfields.calibration.prepare import DEFAULT_LOSS_SCALE, Setup, prepare

#: ``prepare``'s arguments as ``calibrate`` passes its defaults (the start grid of 4096
#: pixels instead of every pixel).
SETUP_DEFAULTS: dict[str, Any] = {
    "estimate": None,
    "estimate_principal_point": True,
    "separate_focals": False,
    "weights": None,
    "mask": None,
    "loss": "cauchy",
    "loss_scale": DEFAULT_LOSS_SCALE,
    "initial": None,
    "max_pixels": 4096,
    "up_weight": 0.5,
    "max_iterations": 200,
    "priors": None,
}


def setup_of(field: pf.PerspectiveField, model: str = "pinhole", **changes: Any) -> Setup:
    """``prepare(field, model, ...)`` with ``SETUP_DEFAULTS`` but for ``changes``."""
    return prepare(field, model, **{**SETUP_DEFAULTS, **changes})
