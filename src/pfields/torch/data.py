"""Training data: random views of panoramas with their exact Perspective Fields.

[`DatasetViews`][pfields.torch.data.DatasetViews] serves a dataset written by
``pfields dataset`` (read with ``pfields.dataset.open``)::

    views = pfields.dataset.open("out")
    loader = DataLoader(pfields.torch.DatasetViews(views), batch_size=16, shuffle=True)

[`PanoramaViews`][pfields.torch.data.PanoramaViews] is a map-style ``torch.utils.data.Dataset``:
item ``i`` draws a camera of any samplable model from the paper's training distribution
([`pfields.sample_cameras`][pfields.sample_cameras]), a yaw, renders the view
([`pfields.render`][pfields.render]), computes the exact field
([`pfields.perspective_field`][pfields.perspective_field])
and optionally applies one of the paper's augmentations from
[`pfields.transforms`][pfields.transforms], which
move the image, the field and the camera together. Items are deterministic in
``(seed, i)``, so a DataLoader with workers gives the same data as one without.

With ``fields="batch"`` an item carries its camera instead of its field:
[`collate_views`][pfields.torch.data.collate_views] gathers the cameras of a batch, and the
losses compute their exact fields at once, on the device of the network's outputs
([`field_targets`][pfields.torch.losses.field_targets]), instead of one by one on the CPU of
the loader's workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray
from torch.utils.data import Dataset, default_collate

from ..cameras import Camera, Pinhole
from ..errors import InvalidInputError
from ..fields import PerspectiveField, perspective_field
from ..panorama import render, sample_cameras
from ..transforms import Transform
from .losses import param_targets

__all__ = ["FIELDS", "Augment", "DatasetViews", "PanoramaViews", "ViewSource", "collate_views"]

#: ``augment(rng, width, height) -> Transform`` bound to the view size, or None (no change).
Augment = Callable[[np.random.Generator, int, int], Transform | None]
#: Where the ground-truth fields are made: per item (``"item"``, NumPy in the loader) or per
#: batch (``"batch"``: items carry their camera; the loss computes the fields on its device).
FIELDS = ("item", "batch")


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
    image: NDArray[Any], field: PerspectiveField | None, camera: Camera, index: int, color: str
) -> dict[str, Any]:
    """A training item: BGR float image (C, H, W), the field or the camera, targets, index."""
    arr = np.asarray(image, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[-1] != 3:
        raise InvalidInputError(f"a view must have shape (H, W, 3); got {arr.shape}")
    if color == "rgb":
        arr = arr[..., ::-1]
    item: dict[str, Any] = {"image": torch.from_numpy(np.ascontiguousarray(arr.transpose(2, 0, 1)))}
    if field is None:
        item["camera"] = camera
    else:
        item["up"] = torch.from_numpy(np.array(field.up, dtype=np.float32))
        item["latitude"] = torch.from_numpy(np.array(field.latitude, dtype=np.float32))
    item["params"] = param_targets(camera)[0]
    item["index"] = torch.tensor(index)
    return item


def collate_views(items: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``DataLoader``'s ``collate_fn`` for items that carry their camera (``fields="batch"``).

    Parameters
    ----------
    items : sequence of dict
        Items of [`PanoramaViews`][pfields.torch.data.PanoramaViews] or
        [`DatasetViews`][pfields.torch.data.DatasetViews].

    Returns
    -------
    dict
        The tensors stacked as by torch's default collate; ``"camera"`` (when the items
        have one) is the list of the batch's cameras, a target for
        [`perspective_loss`][pfields.torch.losses.perspective_loss] and
        [`field_targets`][pfields.torch.losses.field_targets] (which stack them on the
        outputs' device), or for ``pf.stack(cameras, like=tensor)``.
    """
    cameras = [item["camera"] for item in items if "camera" in item]
    if cameras and len(cameras) != len(items):
        raise InvalidInputError("either every item of a batch has a camera or none has")
    batch: dict[str, Any] = default_collate(
        [{k: v for k, v in item.items() if k != "camera"} for item in items]
    )
    if cameras:
        batch["camera"] = cameras
    return batch


def _check_fields(fields: object) -> str:
    if not isinstance(fields, str) or fields not in FIELDS:
        raise InvalidInputError(f"fields must be one of {FIELDS}; got {fields!r}")
    return fields


_SCALES = {np.dtype(np.uint8): 1.0, np.dtype(np.uint16): 255.0 / 65535.0}


class DatasetViews(Dataset[dict[str, Any]]):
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
    fields : {"item", "batch"}, optional
        ``"item"``: each item carries the stored field (after the augmentation);
        ``"batch"``: it carries its camera instead (the stored field is not read), and the
        loss computes the exact fields of the batch's cameras on its device (see
        [`PanoramaViews`][pfields.torch.data.PanoramaViews]).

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
        fields: str = "item",
    ) -> None:
        if color not in ("rgb", "bgr"):
            raise InvalidInputError(f'color must be "rgb" or "bgr"; got {color!r}')
        self.views = views
        self.augment = augment
        self.color = color
        self.seed = int(seed)
        self.fields = _check_fields(fields)

    def __len__(self) -> int:
        return len(self.views)

    def sample(self, index: int) -> tuple[NDArray[Any], PerspectiveField, Camera]:
        """Item ``index`` as NumPy / pfields objects (after the augmentation)."""
        image, field, camera = self._sample(index, with_field=True)
        assert field is not None
        return image, field, camera

    def _sample(
        self, index: int, *, with_field: bool
    ) -> tuple[NDArray[Any], PerspectiveField | None, Camera]:
        if not 0 <= index < len(self.views):
            raise IndexError(f"index {index} out of range for {len(self.views)} items")
        view = self.views[index]
        image, camera = view.image, view.camera
        field = view.field if with_field else None
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, index])
            t = self.augment(rng, camera.width, camera.height)
            if t is not None:
                image, camera = t.image(image), t.camera(camera)
                field = None if field is None else t.field(field)
        return image, field, camera

    def __getitem__(self, index: int) -> dict[str, Any]:
        image, field, camera = self._sample(index, with_field=self.fields == "item")
        scale = _SCALES.get(image.dtype, 255.0)
        arr = np.asarray(image, dtype=np.float32)
        if scale != 1.0:
            arr = np.nan_to_num(arr * np.float32(scale), nan=0.0)
        return _item(arr, field, camera, index, self.color)


class PanoramaViews(Dataset[dict[str, Any]]):
    """Random views of equirectangular panoramas, with fields and camera targets.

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
        Camera distribution of [`pfields.sample_cameras`][pfields.sample_cameras]
        (``"training"``: roll U[−45°, 45°], pitch U[−90°, 90°], vfov U[30°, 120°]).
    model : str, optional
        The cameras' model: any of
        [`samplable_models()`][pfields.panorama.samplers.samplable_models]
        (``"pinhole"`` by default, ``"unified"``, ``"double_sphere"``, ...).
    parameter_ranges : mapping of str to (float, float), optional
        Ranges of the model's own parameters (``{"xi": (0.0, 1.0)}``); default each
        parameter's typical range.
    augment : callable, optional
        ``augment(rng, width, height)`` returns a transform of the same output size (e.g.
        ``pfields.transforms.random_crop``) or None; applied to the image, the field and
        the camera.
    color : {"rgb", "bgr"}, optional
        Channel order of the panoramas; the items are BGR as the networks expect.
    seed : int, optional
        Base seed; item ``i`` uses ``numpy.random.default_rng([seed, i])``.
    fields : {"item", "batch"}, optional
        ``"item"`` (default): each item carries its exact field, computed in the loader
        (NumPy, float32). ``"batch"``: each item carries its camera instead; collate with
        [`collate_views`][pfields.torch.data.collate_views] and pass ``batch["camera"]``
        as the loss's target, which computes the batch's exact fields at once on the
        device of the network's outputs (the field is not computed in the loader).

    Notes
    -----
    Each item is a dict: ``"image"`` ``(3, H, W)`` float32 BGR on 0–255, ``"params"``
    ``(5,)`` ParamNet targets ([`pfields.torch.param_targets`][pfields.torch.param_targets]),
    ``"index"``, and either ``"up"`` ``(H, W, 2)`` and ``"latitude"`` ``(H, W)`` float32
    (radians; NaN where the field is not valid; ``fields="item"``) or ``"camera"`` (the
    pfields camera of the view, after the augmentation; ``fields="batch"``). Torch's
    default collate stacks the first kind;
    [`pfields.torch.perspective_loss`][pfields.torch.perspective_loss] takes
    ``(batch["up"], batch["latitude"])`` or ``batch["camera"]`` as its target.

    The two kinds give the same targets wherever the item's field is valid. A full
    panorama is seen by every pixel the camera defines, so they differ only with an
    augmentation that brings in pixels from outside the rendered view (a rotation's
    corners, a perspective warp's borders): the item's field is invalid there (nothing
    was rendered), the camera's field is defined (the camera still sees the panorama;
    the image is black there).
    """

    def __init__(
        self,
        panoramas: Sequence[NDArray[Any]],
        length: int,
        *,
        width: int = 320,
        height: int = 320,
        preset: str = "training",
        model: str = Pinhole.model,
        parameter_ranges: Mapping[str, Sequence[float]] | None = None,
        augment: Augment | None = None,
        color: str = "rgb",
        seed: int = 0,
        fields: str = "item",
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
        self.model = model
        self.parameter_ranges = parameter_ranges
        self.augment = augment
        self.color = color
        self.seed = int(seed)
        self.fields = _check_fields(fields)
        # the model, preset and ranges checked now, not in a loader's worker
        self._camera(np.random.default_rng(0))

    def __len__(self) -> int:
        return self.length

    def _camera(self, rng: np.random.Generator) -> Camera:
        return sample_cameras(
            1,
            rng,
            model=self.model,
            preset=self.preset,
            width=self.width,
            height=self.height,
            parameter_ranges=self.parameter_ranges,
        )[0]

    def sample(self, index: int) -> tuple[NDArray[Any], PerspectiveField, Camera]:
        """Item ``index`` as NumPy / pfields objects: ``(image RGB-or-as-given, field, camera)``."""
        image, field, camera = self._sample(index, with_field=True)
        assert field is not None
        return image, field, camera

    def _sample(
        self, index: int, *, with_field: bool
    ) -> tuple[NDArray[Any], PerspectiveField | None, Camera]:
        if not 0 <= index < self.length:
            raise IndexError(f"index {index} out of range for {self.length} items")
        rng = np.random.default_rng([self.seed, index])
        pano = self.panoramas[int(rng.integers(len(self.panoramas)))]
        camera = self._camera(rng)
        yaw = float(rng.uniform(-math.pi, math.pi))
        view = render(pano, camera, yaw=yaw)
        field = None
        if with_field:
            field = perspective_field(camera, dtype=np.float32)
            if not view.valid.all():
                field = _mask(field, view.valid)
        image: NDArray[Any] = view.image
        if self.augment is not None:
            t = self.augment(rng, self.width, self.height)
            if t is not None:
                image, camera = t.image(image), t.camera(camera)
                field = None if field is None else t.field(field)
        return image, field, camera

    def __getitem__(self, index: int) -> dict[str, Any]:
        image, field, camera = self._sample(index, with_field=self.fields == "item")
        if image.shape[:2] != (self.height, self.width):
            raise InvalidInputError(
                f"augment must keep the size {(self.height, self.width)}; got {image.shape[:2]}"
            )
        return _item(image, field, camera, index, self.color)


def _mask(field: PerspectiveField, seen: NDArray[np.bool_]) -> PerspectiveField:
    valid = field.valid & seen
    up = np.array(field.up)
    lat = np.array(field.latitude)
    up[~valid] = np.nan
    lat[~valid] = np.nan
    return PerspectiveField(up, lat, valid)
