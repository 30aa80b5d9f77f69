"""The official versions of PerspectiveNet: how each is built, recognised and read out.

A [`Version`][pfields.torch.nn.versions.Version] says which heads and which ParamNet a
released checkpoint has; ``VERSIONS`` holds the five of the official model zoo by name.
The checkpoints ``PerspectiveNet.save_checkpoint`` writes record their version and
architecture under ``RECORD_KEY``; a released file is recognised by its name or its weights;
a ParamNet's raw output becomes a pinhole camera with ``camera_of_params``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Literal

from torch import Tensor

from ...cameras import Pinhole, focal_from_general_vfov
from ...errors import FileFormatError, InvalidInputError
from ..bins import UP_BINS

__all__ = [
    "RECORD_KEY",
    "UP_HEAD_KEY",
    "VERSIONS",
    "VFOV_LIMITS_DEG",
    "Version",
    "camera_of_params",
    "recorded",
    "version_named",
    "version_of_checkpoint",
]


@dataclasses.dataclass(frozen=True)
class Version:
    """How one official version is built and post-processed.

    Attributes
    ----------
    name : str
        Official model-zoo name.
    classification : bool
        Binned heads (73 up classes, 180 latitude classes) rather than regression heads.
    param : {None, "centered", "uncentered"}
        The ParamNet variant, if any.
    checkpoint : str
        File name of the released weights (``cvpr2023.pth``, ...).
    """

    name: str
    classification: bool
    param: Literal["centered", "uncentered"] | None
    checkpoint: str


VERSIONS: dict[str, Version] = {
    v.name: v
    for v in (
        Version("PersNet-360Cities", True, None, "cvpr2023.pth"),
        Version(
            "Paramnet-360Cities-edina-centered",
            False,
            "centered",
            "paramnet_360cities_edina_rpf.pth",
        ),
        Version(
            "Paramnet-360Cities-edina-uncentered",
            False,
            "uncentered",
            "paramnet_360cities_edina_rpfpp.pth",
        ),
        Version("PersNet_Paramnet-GSV-centered", False, "centered", "paramnet_gsv_rpf.pth"),
        Version("PersNet_Paramnet-GSV-uncentered", False, "uncentered", "paramnet_gsv_rpfpp.pth"),
    )
}

#: The key of the version and architecture ``save_checkpoint`` adds to the official layout.
RECORD_KEY = "pfields"

#: The key whose shape tells the binned heads (73 up classes) from the regression heads (2).
UP_HEAD_KEY = "persformer_heads.gravity_head.linear_pred_gravity.weight"


def version_named(version: str) -> Version:
    """The ``Version`` of an official name (an ``InvalidInputError`` listing them otherwise)."""
    if version not in VERSIONS:
        raise InvalidInputError(f"version must be one of {sorted(VERSIONS)}; got {version!r}")
    return VERSIONS[version]


def recorded(
    path: str | os.PathLike[str], record: object, version: str | None, kwargs: dict[str, Any]
) -> tuple[str, dict[str, Any]]:
    """The version and constructor arguments a ``save_checkpoint`` file records."""
    if (
        not isinstance(record, dict)
        or not isinstance(record.get("version"), str)
        or not isinstance(record.get("architecture"), dict)
    ):
        raise FileFormatError(
            f'{path}: "{RECORD_KEY}" must be a dict with "version" (str) and "architecture" '
            "(dict), as PerspectiveNet.save_checkpoint writes"
        )
    saved = str(record["version"])
    if version is not None and version != saved:
        raise InvalidInputError(f"{path} records version {saved!r}; got version={version!r}")
    architecture = dict(record["architecture"])

    def same(a: object, b: object) -> bool:
        if isinstance(a, list | tuple) and isinstance(b, list | tuple):
            return list(a) == list(b)
        return a == b

    free = ("input_size", "drop_path_rate")  # not in the weights: may be changed
    clash = [
        k
        for k, v in kwargs.items()
        if k in architecture and k not in free and not same(v, architecture[k])
    ]
    if clash:
        raise InvalidInputError(
            f"{path} records its architecture; {sorted(clash)} differ from it: leave them out"
        )
    return saved, {**architecture, **kwargs}


def version_of_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> str:
    """The version a checkpoint is: by its released file name, else by its weights."""
    name = os.path.basename(os.fspath(path))
    for version in VERSIONS.values():
        if version.checkpoint == name:
            return version.name
    up_head = state.get(UP_HEAD_KEY)
    if isinstance(up_head, Tensor) and up_head.shape[0] == UP_BINS + 1:
        return "PersNet-360Cities"
    released = ", ".join(f"{v.checkpoint} ({v.name})" for v in VERSIONS.values())
    raise InvalidInputError(
        f"cannot tell the version of {name}: pass version= (one of {sorted(VERSIONS)}); "
        f"the released files are {released}"
    )


#: Limits (degrees) applied to a predicted (general) vfov so that a camera always exists.
VFOV_LIMITS_DEG = (0.5, 179.5)


def camera_of_params(
    raw: Tensor, height: int, width: int, version: Version
) -> tuple[Pinhole | None, dict[str, float]]:
    """The camera of one ParamNet output and the values it was read from.

    Parameters
    ----------
    raw : Tensor, shape (3,) or (5,)
        The ParamNet's output for one image: roll, pitch and (general) vfov over 90°, then
        for the uncentred versions the principal point relative to the image centre.
    height, width : int
        The image's size in pixels.
    version : Version
        Which ParamNet made it.

    Returns
    -------
    camera : Pinhole or None
        None when an output is not finite or no focal length gives the (general) vfov.
    params : dict of str to float
        ``roll_deg``, ``pitch_deg`` and ``vfov_deg`` (or ``general_vfov_deg``, ``rel_cx``,
        ``rel_cy``), as predicted (before the limits that keep a camera).
    """
    values = [float(v) for v in raw.double()]
    if not all(math.isfinite(v) for v in values):
        return None, dict(zip(("raw0", "raw1", "raw2", "raw3", "raw4"), values, strict=True))
    roll_deg, pitch_deg, vfov_deg = (90.0 * v for v in values[:3])
    vfov = math.radians(min(max(vfov_deg, VFOV_LIMITS_DEG[0]), VFOV_LIMITS_DEG[1]))
    # keep a camera for any output: roll wrapped to (-180, 180], pitch clipped to ±90
    roll = math.radians(roll_deg - 360.0 * math.floor((roll_deg + 180.0) / 360.0))
    pitch = math.radians(min(max(pitch_deg, -90.0), 90.0))
    params = {"roll_deg": roll_deg, "pitch_deg": pitch_deg}
    if version.param == "centered":
        params["vfov_deg"] = vfov_deg
        return Pinhole.from_fov(width, height, vfov, roll=roll, pitch=pitch), params
    rel_cx, rel_cy = values[3], values[4]
    params.update(general_vfov_deg=vfov_deg, rel_cx=rel_cx, rel_cy=rel_cy)
    cx = (rel_cx + 0.5) * width
    cy = (rel_cy + 0.5) * height
    try:
        f = focal_from_general_vfov(vfov, width, height, cx, cy)
    except InvalidInputError:
        return None, params
    return Pinhole(width, height, f, f, cx, cy, roll=roll, pitch=pitch), params
