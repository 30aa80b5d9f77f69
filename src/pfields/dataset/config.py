"""The settings of a dataset run, and the check that a resumed run uses the same ones."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from .._checks import check_size, is_choice
from .._version import __version__
from ..cameras import Pinhole
from ..errors import InvalidInputError, PFieldsError
from ..panorama import PRESETS, Interpolation, samplable_models
from ..runner import Store

__all__ = [
    "FIELD_DTYPES",
    "FIELD_FORMATS",
    "IMAGE_FORMATS",
    "MAX_VIEW_PIXELS",
    "MAX_VIEW_SIDE",
    "SETTINGS",
    "DatasetConfig",
    "check_settings",
]

#: The run's settings file in the output folder.
SETTINGS = "dataset.json"
#: How fields are stored: ``npz`` (pfields field files), ``compact`` (16-bit PNG), ``none``.
FIELD_FORMATS = ("npz", "compact", "none")
#: The float types a field is made, decoded or computed in.
FIELD_DTYPES = ("float32", "float64")
#: How views are stored: ``png`` (8/16 bits) or ``exr`` (float32, needs the ``exr`` extra).
IMAGE_FORMATS = ("png", "exr")
#: Largest view side: OpenCV's remap takes at most 32767 pixels a side.
MAX_VIEW_SIDE = 32767
#: Largest view (pixels): a view needs ~40 bytes a pixel while it is made (maps, image,
#: field, encoding), so 2**25 pixels is ~1.3 GB per worker.
MAX_VIEW_PIXELS = 2**25


@dataclasses.dataclass(frozen=True)
class DatasetConfig:
    """Settings of a dataset run; everything that determines the output files.

    Parameters
    ----------
    views_per_panorama : int
        Views drawn from each panorama (≥ 1). A dataset can be extended with more.
    width, height : int
        View size in pixels: each in ``[1, 32767]`` (OpenCV's remap), at most
        ``2**25`` pixels in all.
    model : str
        Camera model of the views: a registered model
        [`pfields.sample_cameras`][pfields.sample_cameras] can draw (default ``"pinhole"``).
    preset : {"training", "stanford2d3d", "tartanair"}
        Camera distribution (``pfields.panorama.PRESETS``).
    seed : int
        Base seed (≥ 0); each view's camera depends on ``(seed, panorama name, view index)``.
    interpolation : {"nearest", "linear", "cubic"}
        Resampling kernel of the views.
    field_dtype : {"float32", "float64"}
        Float type of the fields (stored with ``fields="npz"``, recomputed with ``"none"``).
    fields : {"npz", "compact", "none"}
        How fields are stored: ``"npz"`` pfields field files (exact), ``"compact"`` one
        16-bit PNG per view (up angle ≤ 0.0028°, latitude ≤ 0.0014° from the exact field),
        ``"none"`` not at all (the manifest's camera gives the exact field on load).
    image_format : {"png", "exr"}
        ``"png"``: 8 or 16 bits as the panorama, float panoramas clipped to [0, 1] as
        16 bits; ``"exr"``: float32 (integer panoramas scaled to [0, 1]; needs
        ``openexr``).
    """

    views_per_panorama: int = 4
    width: int = 320
    height: int = 320
    model: str = Pinhole.model
    preset: str = "training"
    seed: int = 0
    interpolation: Interpolation = "linear"
    field_dtype: str = "float32"
    fields: str = "npz"
    image_format: str = "png"

    def __post_init__(self) -> None:
        for name in ("views_per_panorama", "seed", "width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise InvalidInputError(f"{name} must be an int; got {value!r}")
        if self.views_per_panorama < 1:
            raise InvalidInputError(
                f"views_per_panorama must be ≥ 1; got {self.views_per_panorama}"
            )
        if self.seed < 0:
            raise InvalidInputError(f"seed must be ≥ 0; got {self.seed}")
        check_size("width", self.width)
        check_size("height", self.height)
        for name in ("width", "height"):
            if getattr(self, name) > MAX_VIEW_SIDE:
                raise InvalidInputError(
                    f"{name} must lie in [1, {MAX_VIEW_SIDE}] pixels (OpenCV's remap); "
                    f"got {getattr(self, name)}"
                )
        if self.width * self.height > MAX_VIEW_PIXELS:
            raise InvalidInputError(
                f"a view may have at most {MAX_VIEW_PIXELS} pixels (~1.3 GB of work per "
                f"view); got {self.width}×{self.height} = {self.width * self.height}"
            )
        choices: dict[str, tuple[str, ...]] = {
            "model": samplable_models(),
            "preset": tuple(PRESETS),
            "interpolation": ("nearest", "linear", "cubic"),
            "field_dtype": FIELD_DTYPES,
            "fields": FIELD_FORMATS,
            "image_format": IMAGE_FORMATS,
        }
        for name, allowed in choices.items():
            if not is_choice(getattr(self, name), allowed):
                raise InvalidInputError(
                    f"{name} must be one of {allowed}; got {getattr(self, name)!r}"
                )

    def as_dict(self) -> dict[str, Any]:
        """Every setting as plain Python values."""
        return dataclasses.asdict(self)


def check_settings(store: Store, config: DatasetConfig) -> int:
    """Record the settings in a new folder, or check them against a folder's.

    A folder made with the same settings and as many or fewer views per panorama is
    resumed (and extended to ``config.views_per_panorama``); any other difference is
    refused.

    Returns
    -------
    int
        The views per panorama the folder held before (0 for a new folder).

    Raises
    ------
    PFieldsError
        For a folder made with other settings, or with more views per panorama.
    """
    settings = {"pfields_version": __version__, **config.as_dict()}
    previous_views = 0
    if store.exists(SETTINGS):
        try:
            previous = json.loads(store.read_text(SETTINGS))
        except (ValueError, UnicodeDecodeError) as error:
            raise PFieldsError(f"{store.url(SETTINGS)} is not valid JSON ({error})") from error
        if not isinstance(previous, dict):
            raise PFieldsError(f"{store.url(SETTINGS)} is not a settings object")
        key = "views_per_panorama"
        changed = {
            k: (previous.get(k), v)
            for k, v in settings.items()
            if k != key and previous.get(k) != v
        }
        if changed:
            raise PFieldsError(
                f"{store.location} holds a dataset made with other settings {changed} "
                "(old, new); use another output folder or the same settings to resume"
            )
        stored = previous.get(key)
        if not isinstance(stored, int) or stored < 1:
            raise PFieldsError(f"{store.url(SETTINGS)}: {key} must be a positive int")
        previous_views = stored
        if config.views_per_panorama < previous_views:
            raise PFieldsError(
                f"{store.location} holds {previous_views} views per panorama; ask for "
                f"{previous_views} or more (more extends the dataset), not "
                f"{config.views_per_panorama}"
            )
        if config.views_per_panorama == previous_views:
            return previous_views
    store.write_text(SETTINGS, json.dumps(settings, indent=2, sort_keys=True) + "\n")
    return previous_views
