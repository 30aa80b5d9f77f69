"""Which plugin fits which model: the analytic ones, and the generic one for the rest."""

from __future__ import annotations

from ..cameras import MODELS, Camera, IntrinsicCamera
from ..errors import InvalidInputError
from .base import ModelCalibration
from .equirectangular import EquirectangularCalibration
from .pinhole import PinholeCalibration
from .unified import UnifiedCalibration

__all__ = ["calibratable_models", "calibration_for"]

#: The models with an analytic plugin; every other calibratable model uses the generic one.
_PLUGINS: dict[type[IntrinsicCamera], ModelCalibration] = {
    p.model: p
    for p in (PinholeCalibration(), UnifiedCalibration(), EquirectangularCalibration())
    if p.model is not None
}
_GENERIC = ModelCalibration()


def calibration_for(model: type[Camera]) -> ModelCalibration:
    """The plugin that fits ``model``: its own, or the generic one."""
    if not (isinstance(model, type) and issubclass(model, IntrinsicCamera)):
        raise InvalidInputError(
            f"{getattr(model, '__name__', model)} cannot be calibrated: only models with "
            f"focal lengths and a principal point can ({', '.join(calibratable_models())})"
        )
    return _PLUGINS.get(model, _GENERIC)


def calibratable_models() -> tuple[str, ...]:
    """Registered models ``calibrate`` fits (those with focal lengths and a principal point)."""
    return tuple(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))
