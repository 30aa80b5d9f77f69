"""The settings of a dataset run, and the check that a resumed run uses the same ones."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from .._version import __version__
from ..cameras import Pinhole
from ..errors import PFieldsError
from ..panorama import Interpolation
from .files import write_text

__all__ = ["SETTINGS", "DatasetConfig", "check_settings"]

#: The run's settings file in the output folder.
SETTINGS = "dataset.json"


@dataclasses.dataclass(frozen=True)
class DatasetConfig:
    """Settings of a dataset run; everything that determines the output files.

    Parameters
    ----------
    views_per_panorama : int
        Views drawn from each panorama.
    width, height : int
        View size in pixels.
    model : str
        Camera model of the views: a registered model
        [`pfields.sample_cameras`][pfields.sample_cameras] can
        draw (default ``"pinhole"``).
    preset : {"training", "stanford2d3d", "tartanair"}
        Camera distribution (``pfields.panorama.PRESETS``).
    seed : int
        Base seed; each view's camera depends on ``(seed, panorama name, view index)`` only.
    interpolation : {"nearest", "linear", "cubic"}
        Resampling kernel of the views.
    field_dtype : {"float32", "float64"}
        Float type of the saved fields.
    """

    views_per_panorama: int = 4
    width: int = 320
    height: int = 320
    model: str = Pinhole.model
    preset: str = "training"
    seed: int = 0
    interpolation: Interpolation = "linear"
    field_dtype: str = "float32"


def check_settings(target: Path, config: DatasetConfig) -> None:
    """Record the settings in a new folder, or refuse a folder made with other ones."""
    settings = {"pfields_version": __version__, **dataclasses.asdict(config)}
    path = target / SETTINGS
    if path.exists():
        try:
            previous = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as error:
            raise PFieldsError(f"{path} is not valid JSON ({error})") from error
        changed = {k: (previous.get(k), v) for k, v in settings.items() if previous.get(k) != v}
        if changed:
            raise PFieldsError(
                f"{target} holds a dataset made with other settings {changed} "
                "(old, new); use another OUT_DIR or the same settings to resume"
            )
        return
    write_text(path, json.dumps(settings, indent=2, sort_keys=True) + "\n")
