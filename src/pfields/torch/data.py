"""Training data: random views of panoramas with their exact Perspective Fields.

[`DatasetViews`][pfields.torch.data.DatasetViews] serves a dataset written by
``pfields dataset`` (read with ``pfields.dataset.open``)::

    views = pfields.dataset.open("out")
    loader = DataLoader(pfields.torch.DatasetViews(views), batch_size=16, shuffle=True)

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
from typing import Any, Protocol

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

__all__ = ["Augment", "DatasetViews", "PanoramaViews", "ViewSource"]

#: ``augment(rng, width, height) -> Transform`` bound to the view size, or None (no change).
Augment = Callable[[np.random.Generator, int, int], Transform | None]


class ViewSource(Protocol):
    """What [`DatasetViews`][pfields.torch.data.DatasetViews] reads: one view of a dataset.

    ``pfields.dataset.ViewRecord`` is one (``pfields.dataset.open(out)[i]``).
    """

    @property
    def image(self) -> NDArray[Any]:
        """The view, ``(H, W, 3)`` RGB (uint8, uint16 or float)."""

    @property
    def field(self) -> PerspectiveField:
        """The view's exact field, ``(H, W)``."""

    @property
    def camera(self) -> Camera:
        """The view's camera."""


def _item(
    image: NDArray[Any], field: PerspectiveField, camera: Camera, index: int, color: str
) -> dict[str, Tensor]:
    """A training item: BGR float image (C, H, W), up, latitude, ParamNet targets, index."""
    arr = np.asarray(image, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise InvalidInputError(f"a view must have shape (H, W, 3); got {arr.shape}")
    if color == "rgb":
        arr = arr[..., ::-1]
    return {
        "image": torch.from_numpy(np.ascontiguousarray(arr.transpose(2, 0, 1))),
        "up": torch.from_numpy(np.array(field.up, dtype=np.float32)),
        "latitude": torch.from_numpy(np.array(field.latitude, dtype=np.float32)),
        "params": param_targets(camera)[0],
        "index": torch.tensor(index),
    }


_SCALES = {np.dtype(np.uint8): 1.0, np.dtype(np.uint16): 255.0 / 65535.0}


class DatasetViews(Dataset[dict[str, Tensor]]):
    """The views of a dataset on disk, with their fields and camera targets.

    Parameters
    ----------
    views : sequence of ViewSource
        Usually ``pfields.dataset.open(out)``: each element has ``image``, ``field``
        (loaded, decoded or recomputed from the camera) and ``camera``.
    augment : callable, optional
        ``augment(rng, width, height)`` returns a transform (e.g.
        ``pfields.transforms.random_crop``) or None; applied to the image, the field and
        the camera together. Its output size must be the same for every item (to stack).
    color : {"rgb", "bgr"}, optional
        Channel order of the stored views (``pfields dataset`` writes RGB).
    seed : int, optional
        Item ``i`` augments with ``numpy.random.default_rng([seed, i])``: the same data
        with or without DataLoader workers.

    Notes
    -----
    Items are dicts as in [`PanoramaViews`][pfields.torch.data.PanoramaViews]; the image is
    on 0–255 whatever the stored bit depth (16-bit views are scaled by 255/65535, float
    views by 255).
    """

    def __init__(
        self,
        views: Sequence[ViewSource],
        *,
        augment: Augment | None = None,
        color: str = "rgb",
        seed: int = 0,
    ) -> None:
        if color not in ("rgb", "bgr"):
            raise InvalidInputError(f'color must be "rgb" or "bgr"; got {color!r}')
        self.views = views
        self.augment = augment
        self.color = color
        self.seed = int(seed)

    def __len__(self) -> int:
        return len(self.views)

    def sample(self, index: int) -> tuple[NDArray[Any], PerspectiveField, Camera]:
        """Item ``index`` as NumPy / pfields objects (after the augmentation)."""
        if not 0 <= index < len(self.views):
            raise IndexError(f"index {index} out of range for {len(self.views)} items")
        view = self.views[index]
        image, field, camera = view.image, view.field, view.camera
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, index])
            t = self.augment(rng, camera.width, camera.height)
            if t is not None:
                image, field, camera = t.image(image), t.field(field), t.camera(camera)
        return image, field, camera

    def __getitem__(self, index: int) -> dict[str, Tensor]:
        image, field, camera = self.sample(index)
        scale = _SCALES.get(image.dtype, 255.0)
        arr = np.asarray(image, dtype=np.float32)
        if scale != 1.0:
            arr = np.nan_to_num(arr * np.float32(scale), nan=0.0)
        return _item(arr, field, camera, index, self.color)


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
        return _item(image, field, camera, index, self.color)


def _mask(field: PerspectiveField, seen: NDArray[np.bool_]) -> PerspectiveField:
    valid = field.valid & seen
    up = np.array(field.up)
    lat = np.array(field.latitude)
    up[~valid] = np.nan
    lat[~valid] = np.nan
    return PerspectiveField(up, lat, valid)
