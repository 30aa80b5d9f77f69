"""Training data: random views of panoramas with their exact Perspective Fields.

[`PanoramaViews`][pfields.torch.data.PanoramaViews] is a map-style ``torch.utils.data.Dataset``:
item ``i`` draws a camera
from the paper's training distribution ([`pfields.sample_cameras`][pfields.sample_cameras]), a yaw,
renders the
view ([`pfields.render`][pfields.render]), computes the exact field
([`pfields.perspective_field`][pfields.perspective_field])
and optionally applies one of the paper's augmentations from
[`pfields.transforms`][pfields.transforms], which
move the image, the field and the camera together. Items are deterministic in
``(seed, i)``, so a DataLoader with workers gives the same data as one without.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor
from torch.utils.data import Dataset

from ..cameras import Camera
from ..errors import InvalidInputError
from ..fields import PerspectiveField, perspective_field
from ..panorama import render, sample_cameras
from ..transforms import Transform
from .losses import param_targets

__all__ = ["Augment", "PanoramaViews"]

#: ``augment(rng, width, height) -> Transform`` bound to the view size, or None (no change).
Augment = Callable[[np.random.Generator, int, int], Transform | None]


class PanoramaViews(Dataset[dict[str, Tensor]]):
    """Random pinhole views of equirectangular panoramas, with fields and camera targets.

    Parameters
    ----------
    panoramas : sequence of ndarray, each shape (H, 2H, 3)
        ``uint8`` equirectangular panoramas (e.g.
        [`pfields.synthetic_panorama`][pfields.synthetic_panorama]).
    length : int
        Number of items.
    width, height : int, optional
        View size in pixels (the network input; multiples of 32 for PerspectiveNet).
    preset : str, optional
        Camera distribution of [`pfields.sample_cameras`][pfields.sample_cameras] (``"training"``:
        roll
        U[−45°, 45°], pitch U[−90°, 90°], vfov U[30°, 120°]).
    augment : callable, optional
        ``augment(rng, width, height)`` returns a transform of the same output size (e.g.
        ``pfields.transforms.random_crop``) or None; applied to the image, the field and
        the camera.
    color : {"rgb", "bgr"}, optional
        Channel order of the panoramas; the items are BGR as the networks expect.
    seed : int, optional
        Base seed; item ``i`` uses ``numpy.random.default_rng([seed, i])``.

    Notes
    -----
    Each item is a dict of tensors: ``"image"`` ``(3, H, W)`` float32 BGR on 0–255,
    ``"up"`` ``(H, W, 2)`` and ``"latitude"`` ``(H, W)`` float32 (radians; NaN where the
    field is not valid or the panorama is not seen), ``"params"`` ``(5,)`` ParamNet targets
    ([`pfields.torch.param_targets`][pfields.torch.param_targets]) and ``"index"``. The default
    collate function
    stacks them; [`pfields.torch.perspective_loss`][pfields.torch.perspective_loss] takes
    ``(batch["up"],
    batch["latitude"])`` as its target.
    """

    def __init__(
        self,
        panoramas: Sequence[NDArray[Any]],
        length: int,
        *,
        width: int = 320,
        height: int = 320,
        preset: str = "training",
        augment: Augment | None = None,
        color: str = "rgb",
        seed: int = 0,
    ) -> None:
        if not panoramas:
            raise InvalidInputError("panoramas must hold at least one panorama")
        for k, pano in enumerate(panoramas):
            if pano.ndim != 3 or pano.shape[-1] != 3:
                raise InvalidInputError(
                    f"panorama {k} must have shape (H, W, 3); got {tuple(pano.shape)}"
                )
        if color not in ("rgb", "bgr"):
            raise InvalidInputError(f'color must be "rgb" or "bgr"; got {color!r}')
        if length < 0:
            raise InvalidInputError(f"length must be ≥ 0; got {length}")
        self.panoramas = list(panoramas)
        self.length = int(length)
        self.width, self.height = int(width), int(height)
        self.preset = preset
        self.augment = augment
        self.color = color
        self.seed = int(seed)

    def __len__(self) -> int:
        return self.length

    def sample(self, index: int) -> tuple[NDArray[Any], PerspectiveField, Camera]:
        """Item ``index`` as NumPy / pfields objects: ``(image RGB-or-as-given, field, camera)``."""
        if not 0 <= index < self.length:
            raise IndexError(f"index {index} out of range for {self.length} items")
        rng = np.random.default_rng([self.seed, index])
        pano = self.panoramas[int(rng.integers(len(self.panoramas)))]
        camera = sample_cameras(1, rng, preset=self.preset, width=self.width, height=self.height)[0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        view = render(pano, camera, yaw=yaw)
        field = perspective_field(camera, dtype=np.float32)
        if not view.valid.all():
            field = _mask(field, view.valid)
        image: NDArray[Any] = view.image
        if self.augment is not None:
            t = self.augment(rng, self.width, self.height)
            if t is not None:
                image, field, camera = t.image(image), t.field(field), t.camera(camera)
        return image, field, camera

    def __getitem__(self, index: int) -> dict[str, Tensor]:
        image, field, camera = self.sample(index)
        if field.shape != (self.height, self.width):
            raise InvalidInputError(
                f"augment must keep the size {(self.height, self.width)}; got {field.shape}"
            )
        arr = np.asarray(image, dtype=np.float32)
        if self.color == "rgb":
            arr = arr[..., ::-1]
        return {
            "image": torch.from_numpy(np.ascontiguousarray(arr.transpose(2, 0, 1))),
            "up": torch.from_numpy(np.array(field.up, dtype=np.float32)),
            "latitude": torch.from_numpy(np.array(field.latitude, dtype=np.float32)),
            "params": param_targets(camera)[0],
            "index": torch.tensor(index),
        }


def _mask(field: PerspectiveField, seen: NDArray[np.bool_]) -> PerspectiveField:
    valid = field.valid & seen
    up = np.array(field.up)
    lat = np.array(field.latitude)
    up[~valid] = np.nan
    lat[~valid] = np.nan
    return PerspectiveField(up, lat, valid)
