"""Camera parameters from Perspective Fields.

[`calibrate`][pfields.calibration.calibrate] fits a camera model (roll, pitch, focal, principal
point and the model's
own parameters, e.g. ξ of the unified model) to a field by robust nonlinear least squares
over a regular subsample of its pixels, from a closed-form start that needs no guess. The
result carries the camera, the solver's report and a covariance scaled by the residual
variance. [`perturb_field`][pfields.calibration.perturb_field] is the noise protocol of the
benchmark.

The modules:

- ``solve``: [`calibrate`][pfields.calibration.calibrate], the driver;
- ``batched``: [`calibrate_batch`][pfields.calibration.batched.calibrate_batch], ``B`` fields
  at once on their array library (NumPy, torch), differentiable;
- ``result``: [`CalibrationResult`][pfields.calibration.CalibrationResult] and the uncertainty;
- ``samples``: the pixel grid;
- ``problem``: parameter vectors and generic residuals;
- [`base`][pfields.calibration.base]: the plugin interface (and the generic plugin);
- one module per model plugin: ``pinhole``,
  ``unified``, ``equirectangular``;
  ``generic`` (starting points for any model);
- ``initial``: closed-form starts;
- ``noise``: [`perturb_field`][pfields.calibration.perturb_field].
"""

from __future__ import annotations

from .base import ModelCalibration
from .batched import BatchCalibration, calibrate_batch
from .many import ManyCalibrationResult, calibrate_many
from .noise import perturb_field
from .result import CalibrationResult
from .solve import (
    DEFAULT_LOSS,
    DEFAULT_LOSS_SCALE,
    DEFAULT_MAX_PIXELS,
    Loss,
    calibratable_models,
    calibrate,
    calibration_for,
)

__all__ = [
    "DEFAULT_LOSS",
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "BatchCalibration",
    "CalibrationResult",
    "Loss",
    "ManyCalibrationResult",
    "ModelCalibration",
    "calibratable_models",
    "calibrate",
    "calibrate_batch",
    "calibrate_many",
    "calibration_for",
    "perturb_field",
]
