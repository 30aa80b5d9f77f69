"""Camera parameters from Perspective Fields.

:func:`calibrate` fits a camera model (roll, pitch, focal, principal point and the model's
own parameters, e.g. ξ of the unified model) to a field by robust nonlinear least squares
over a regular subsample of its pixels, from a closed-form start that needs no guess. The
result carries the camera, the solver's report and a covariance scaled by the residual
variance. :func:`perturb_field` is the noise protocol of the benchmark.

The modules:

- :mod:`~pfields.calibration.solve`: :func:`calibrate`, the driver;
- :mod:`~pfields.calibration.result`: :class:`CalibrationResult` and the uncertainty;
- :mod:`~pfields.calibration.samples`: the pixel grid;
- :mod:`~pfields.calibration.problem`: parameter vectors and generic residuals;
- :mod:`~pfields.calibration.base`: the plugin interface (and the generic plugin);
- one module per model plugin: :mod:`~pfields.calibration.pinhole`,
  :mod:`~pfields.calibration.unified`, :mod:`~pfields.calibration.equirectangular`;
  :mod:`~pfields.calibration.generic` (starting points for any model);
- :mod:`~pfields.calibration.initial`: closed-form starts;
- :mod:`~pfields.calibration.noise`: :func:`perturb_field`.
"""

from __future__ import annotations

from .base import ModelCalibration
from .noise import perturb_field
from .result import CalibrationResult
from .solve import (
    DEFAULT_LOSS_SCALE,
    DEFAULT_MAX_PIXELS,
    Loss,
    calibratable_models,
    calibrate,
    calibration_for,
)

__all__ = [
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "CalibrationResult",
    "Loss",
    "ModelCalibration",
    "calibratable_models",
    "calibrate",
    "calibration_for",
    "perturb_field",
]
