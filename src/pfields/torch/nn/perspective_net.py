"""PerspectiveNet and ParamNet: the paper's networks, loadable from the official checkpoints.

``PerspectiveNet`` = MiT-B3 backbone + low-level encoder + two DPT-style heads (up and
latitude), plus, for the ParamNet versions, a ConvNeXt-T (``param_net``) that regresses the
camera from the predicted fields. The module tree reproduces the official state_dict keys,
shapes and dtypes exactly, so ``load_state_dict(torch.load(path)["model"], strict=True)``
works on the released files
([`PerspectiveNet.from_checkpoint`][pfields.torch.nn.perspective_net.PerspectiveNet.from_checkpoint]).

Versions (names as in the official model zoo):

=====================================  ==============  ====================================
version                                heads           camera
=====================================  ==============  ====================================
``PersNet-360Cities``                  bins (73, 180)  —
``Paramnet-360Cities-edina-centered``  regression      roll, pitch, vfov (centred)
``Paramnet-360Cities-edina-uncentered``  regression    roll, pitch, FoV*, rel_cx, rel_cy
``PersNet_Paramnet-GSV-centered``      regression      roll, pitch, vfov (centred)
``PersNet_Paramnet-GSV-uncentered``    regression      roll, pitch, FoV*, rel_cx, rel_cy
=====================================  ==============  ====================================
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import Tensor, nn

from ..._files import replacing
from ...cameras import Pinhole
from ...errors import FileFormatError, InvalidInputError, InvalidTypeError
from ...fields import PerspectiveField
from ..bins import LATITUDE_BINS, UP_BINS, decode_latitude_logits, decode_up_logits
from .convnext import ConvNeXt
from .heads import LowLevelEncoder, PersformerHeads
from .mit import MixTransformer
from .resize import pil_bilinear_resize
from .versions import (
    RECORD_KEY,
    camera_of_params,
    recorded,
    version_named,
    version_of_checkpoint,
)

__all__ = ["ParamNet", "PerspectiveNet", "Prediction"]

#: Per-channel means (B, G, R) on the 0–255 scale subtracted from the input; std is 1.
PIXEL_MEAN = (103.53, 116.28, 123.675)
PIXEL_STD = (1.0, 1.0, 1.0)
#: Side of the square network input (the official ``DATALOADER.RESIZE``).
INPUT_SIZE = 320
#: Side of the field map fed to the uncentered ParamNet (nearest resize).
PARAMNET_INPUT_SIZE = 64


#: The widths and depths of ``PerspectiveNet.tiny``.
_TINY: dict[str, Any] = {
    "dims": (16, 32, 64, 128),
    "heads": (1, 1, 2, 4),
    "depths": (1, 1, 1, 1),
    "embed_dim": 32,
    "fusion_dim": 32,
    "low_level_dim": 16,
    "head_dims": (16, 16),
    "paramnet_depths": (1, 1, 1, 1),
    "paramnet_dims": (16, 32, 64, 128),
    "drop_path_rate": 0.0,
}


class ParamNet(nn.Module):
    """ConvNeXt regressor of the camera from a predicted field (checkpoint name ``param_net``).

    Parameters
    ----------
    centered : bool
        Centred versions see the 3-channel field at the head resolution; uncentered ones
        resize it to ``input_size × input_size`` (nearest) first.
    input_size : int, optional
        Side of the uncentered input (64 in the official configs).
    depths, dims : sequence of 4 int, optional
        ConvNeXt stage depths and widths (ConvNeXt-T by default).
    """

    def __init__(
        self,
        centered: bool,
        input_size: int = PARAMNET_INPUT_SIZE,
        depths: Sequence[int] = (3, 3, 9, 3),
        dims: Sequence[int] = (96, 192, 384, 768),
    ) -> None:
        super().__init__()
        self.centered = centered
        self.input_size = input_size
        self.backbone = ConvNeXt(in_channels=3, outputs=5, depths=depths, dims=dims)

    def forward(self, up: Tensor, sin_latitude: Tensor) -> Tensor:
        """Fields to raw outputs.

        Parameters
        ----------
        up : Tensor, shape (B, 2, H, W)
            Unit up vectors from the regression head.
        sin_latitude : Tensor, shape (B, 1, H, W)
            ``sin(latitude)`` in ``[-1, 1]``.

        Returns
        -------
        Tensor, shape (B, 5)
            ``(roll, pitch, vfov) / 90°`` and ``(rel_cx, rel_cy)`` (the last two are not
            trained in the centred versions).
        """
        x = torch.cat([up, sin_latitude], dim=1)
        if not self.centered:
            x = F.interpolate(x, size=(self.input_size, self.input_size), mode="nearest")
        return self.backbone(x)  # type: ignore[no-any-return]


@dataclasses.dataclass(frozen=True)
class Prediction:
    """What ``PerspectiveNet.predict`` returns for one image.

    Attributes
    ----------
    field : PerspectiveField
        ``up (H, W, 2)`` unit vectors in pixel axes and ``latitude (H, W)`` in radians, at
        the original image size (pixel centres at ``+0.5``); float32.
    confidence : ndarray of float32, shape (H, W), or None
        For binned heads, the geometric mean of the up and latitude arg-max probabilities,
        in ``[0, 1]``; ``None`` for regression heads (they give no probabilities).
    camera : Pinhole or None
        The ParamNet camera for the original image size (ParamNet versions), else None;
        also None when the outputs are not finite or describe no pinhole (a principal
        point outside the image, or a FoV* no focal length reaches).
    raw_params : dict of str to float
        The raw ParamNet predictions, ``roll_deg``, ``pitch_deg`` and ``vfov_deg``
        (centred versions) or ``general_vfov_deg``, ``rel_cx``, ``rel_cy`` (uncentered);
        empty without ParamNet. The camera clips them to valid ranges (vfov to
        [0.5°, 179.5°], pitch to ±90°, roll wrapped), which matters only for untrained
        weights.
    """

    field: PerspectiveField
    confidence: NDArray[np.float32] | None
    camera: Pinhole | None
    raw_params: dict[str, float]


class PerspectiveNet(nn.Module):
    """The PerspectiveFields network of one official version.

    Parameters
    ----------
    version : str, optional
        One of ``VERSIONS`` (default ``"PersNet-360Cities"``).
    dims, heads, depths, sr_ratios : sequence of 4 int, optional
        MiT backbone (MiT-B3 by default).
    embed_dim, fusion_dim, low_level_dim : int, optional
        Head widths (768, 256, 64 in the official networks).
    head_dims : (int, int), optional
        Widths of the two last 3×3 convs of each head (64, 32).
    paramnet_depths, paramnet_dims : sequence of 4 int, optional
        ConvNeXt of the ParamNet versions (ConvNeXt-T by default).
    input_size : int, optional
        Side of the square input
        [`predict`][pfields.torch.nn.perspective_net.PerspectiveNet.predict] resizes to (320; a
        multiple of 32).
    drop_path_rate : float, optional
        Stochastic depth in the backbone while training (0.1 as the official MiT-B3).

    Notes
    -----
    Input convention ([`forward`][pfields.torch.nn.perspective_net.PerspectiveNet.forward]): BGR on
    the 0–255 scale ([`predict`][pfields.torch.nn.perspective_net.PerspectiveNet.predict] takes
    RGB images and converts); the buffers
    ``pixel_mean = (103.53, 116.28, 123.675)`` and ``pixel_std = 1`` are not persistent
    (not in the state_dict), as in the official model.
    """

    pixel_mean: Tensor
    pixel_std: Tensor

    def __init__(
        self,
        version: str = "PersNet-360Cities",
        *,
        dims: Sequence[int] = (64, 128, 320, 512),
        heads: Sequence[int] = (1, 2, 5, 8),
        depths: Sequence[int] = (3, 4, 18, 3),
        sr_ratios: Sequence[int] = (8, 4, 2, 1),
        embed_dim: int = 768,
        fusion_dim: int = 256,
        low_level_dim: int = 64,
        head_dims: tuple[int, int] = (64, 32),
        paramnet_depths: Sequence[int] = (3, 3, 9, 3),
        paramnet_dims: Sequence[int] = (96, 192, 384, 768),
        input_size: int = INPUT_SIZE,
        drop_path_rate: float = 0.1,
    ) -> None:
        super().__init__()
        self.version = version_named(version)
        if input_size < 32 or input_size % 32:
            raise InvalidInputError(f"input_size must be a multiple of 32; got {input_size}")
        self.input_size = input_size
        #: The constructor's arguments after ``version`` (what ``save_checkpoint`` records).
        self.architecture: dict[str, Any] = {
            "dims": [int(v) for v in dims],
            "heads": [int(v) for v in heads],
            "depths": [int(v) for v in depths],
            "sr_ratios": [int(v) for v in sr_ratios],
            "embed_dim": int(embed_dim),
            "fusion_dim": int(fusion_dim),
            "low_level_dim": int(low_level_dim),
            "head_dims": [int(v) for v in head_dims],
            "paramnet_depths": [int(v) for v in paramnet_depths],
            "paramnet_dims": [int(v) for v in paramnet_dims],
            "input_size": int(input_size),
            "drop_path_rate": float(drop_path_rate),
        }
        self.backbone = MixTransformer(dims, heads, depths, sr_ratios, 4, drop_path_rate)
        self.ll_enc = LowLevelEncoder(low_level_dim)
        classes = self.version.classification
        self.persformer_heads = PersformerHeads(
            UP_BINS + 1 if classes else 2,
            LATITUDE_BINS if classes else 1,
            in_dims=tuple(dims),  # type: ignore[arg-type]
            embed_dim=embed_dim,
            fusion_dim=fusion_dim,
            low_level_dim=low_level_dim,
            head_dims=tuple(head_dims),
        )
        self.param_net: ParamNet | None = None
        if self.version.param is not None:
            self.param_net = ParamNet(
                self.version.param == "centered", depths=paramnet_depths, dims=paramnet_dims
            )
        self.register_buffer("pixel_mean", torch.tensor(PIXEL_MEAN).view(3, 1, 1), False)
        self.register_buffer("pixel_std", torch.tensor(PIXEL_STD).view(3, 1, 1), False)

    @classmethod
    def tiny(cls, version: str = "PersNet-360Cities", input_size: int = 64) -> PerspectiveNet:
        """A width-reduced network (same structure, ~0.8 M parameters) for CPU training demos.

        Every stage has one block and a quarter (or less) of the official widths; the
        ParamNet versions get a ConvNeXt of the same reduced size.
        """
        return cls(version, input_size=input_size, **_TINY)

    @classmethod
    def from_checkpoint(
        cls, path: str | os.PathLike[str], *, version: str | None = None, **kwargs: Any
    ) -> PerspectiveNet:
        """Load an official checkpoint (``torch.load(path)["model"]``, strict).

        Parameters
        ----------
        path : path-like
            A local ``.pth`` file (nothing is downloaded). Loaded with
            ``map_location="cpu", weights_only=True``.
        version : str, optional
            Which official version the file is (see ``VERSIONS``). Default: from the file
            name when it is a released one (``cvpr2023.pth``, ``paramnet_gsv_rpf.pth``, ...,
            ``Version.checkpoint``), else from the weights when only one version fits them:
            binned heads are ``PersNet-360Cities``; the four ParamNet versions share one
            layout, so a renamed ParamNet file needs ``version``.
        **kwargs
            Passed to the constructor (e.g. ``input_size``).

        Returns
        -------
        PerspectiveNet
            In eval mode, on the CPU.

        Raises
        ------
        FileFormatError
            If the file is not a checkpoint with a ``"model"`` state_dict, or its keys or
            shapes do not match ``version``.
        InvalidInputError
            If ``version`` is not given and cannot be told from the file.
        A file written by
        [`save_checkpoint`][pfields.torch.nn.perspective_net.PerspectiveNet.save_checkpoint]
        also records the version and the architecture (e.g. a trained ``tiny`` network):
        both are taken from it (``version`` and the layer sizes in ``kwargs`` must then agree
        or be left out; ``input_size`` and ``drop_path_rate`` may be changed).
        """
        try:
            checkpoint = torch.load(os.fspath(path), map_location="cpu", weights_only=True)
        except FileNotFoundError:
            raise
        except Exception as error:
            raise FileFormatError(f"{path} is not a loadable torch checkpoint: {error}") from error
        if not isinstance(checkpoint, dict) or not isinstance(checkpoint.get("model"), dict):
            raise FileFormatError(
                f'{path} must hold a dict with the weights under "model" (detectron2 '
                "checkpoint format)"
            )
        state = checkpoint["model"]
        record = checkpoint.get(RECORD_KEY)
        if record is not None:
            version, kwargs = recorded(path, record, version, kwargs)
        if version is None:
            version = version_of_checkpoint(path, state)
        net = cls(version, **kwargs)
        try:
            net.load_state_dict(state, strict=True)
        except RuntimeError as error:
            raise FileFormatError(f"{path} does not match version {version!r}: {error}") from error
        return net.eval()

    def save_checkpoint(self, path: str | os.PathLike[str]) -> None:
        """Save the weights as an official checkpoint, plus the version and architecture.

        The file is ``{"model": state_dict, "pfields": {"version", "architecture"}}``: the
        official layout (other tools read ``"model"``), and
        [`from_checkpoint`][pfields.torch.nn.perspective_net.PerspectiveNet.from_checkpoint]
        rebuilds this network from it whatever its file name and size (a ``tiny`` one too).

        Parameters
        ----------
        path : path-like
            The file to write (``.pth`` by convention).
        """
        record = {"version": self.version.name, "architecture": dict(self.architecture)}
        with replacing(os.fspath(path)) as tmp:  # a failed write keeps the previous file
            torch.save({"model": self.state_dict(), RECORD_KEY: record}, tmp)

    def forward(self, images: Tensor) -> dict[str, Tensor]:
        """Network outputs at the input resolution.

        Parameters
        ----------
        images : Tensor, shape (B, 3, H, W)
            BGR on the 0–255 scale (``H, W`` multiples of 32).

        Returns
        -------
        dict
            ``"up"``: ``(B, 73, H, W)`` logits (binned heads) or ``(B, 2, H, W)`` unit
            vectors (regression heads); ``"latitude"``: ``(B, 180, H, W)`` logits or
            ``(B, 1, H, W)`` ``sin(latitude)`` clamped to ``[-1, 1]``; for ParamNet versions
            ``"params"``: ``(B, 5)`` raw outputs (see
            [`ParamNet`][pfields.torch.nn.perspective_net.ParamNet]).
        """
        if images.ndim != 4 or images.shape[1] != 3:
            raise InvalidInputError(
                f"images must have shape (B, 3, H, W); got {tuple(images.shape)}"
            )
        if images.shape[-2] % 32 or images.shape[-1] % 32:
            raise InvalidInputError(
                f"image height and width must be multiples of 32; got {tuple(images.shape[-2:])}"
            )
        x = (images - self.pixel_mean) / self.pixel_std
        features = self.backbone(x)
        low_level = self.ll_enc(x)
        up = self.persformer_heads.gravity_head(features, low_level)
        latitude = self.persformer_heads.latitude_head(features, low_level)
        if not self.version.classification:
            up = F.normalize(up, dim=1)
            latitude = torch.clamp(latitude, -1.0, 1.0)
        out = {"up": up, "latitude": latitude}
        if self.param_net is not None:
            out["params"] = self.param_net(up, latitude)
        return out

    def preprocess(
        self,
        images: Sequence[NDArray[Any]],
        *,
        color: str = "rgb",
        resize: str = "official",
    ) -> Tensor:
        """Images to the network input: BGR on the 0–255 scale, resized to the square.

        Parameters
        ----------
        images : sequence of ndarray, each shape (H, W, 3)
            ``uint8``, or float on the 0–255 scale, in the ``color`` channel order.
        color : {"rgb", "bgr"}, optional
            Channel order of the inputs: RGB by default, as
            [`pfields.read_image`][pfields.read_image] returns; ``"bgr"`` for OpenCV's
            ``imread`` (the official ``inference(img_bgr)``).
        resize : {"official", "antialias"}, optional
            ``"official"`` (default) resizes as the official pipeline does (its
            ``ResizeTransform``): a ``uint8`` image with Pillow's bilinear filter, bit for
            bit ([`pil_bilinear_resize`][pfields.torch.nn.resize.pil_bilinear_resize]:
            antialiased, two passes, rounded to ``uint8`` after each); a float image with
            ``torch.nn.functional.interpolate(mode="bilinear", align_corners=False)`` in
            its own precision, not antialiased, not rounded. ``"antialias"`` is one
            antialiased bilinear resize in float32 with no rounding: the better choice
            for float images shrunk several times (the official float route aliases), but
            not what the networks were trained on for ``uint8`` images (one value in six
            differs from Pillow's by one level).

        Returns
        -------
        Tensor, shape (B, 3, S, S)
            float32, BGR, on the network's device (``S`` is ``input_size``).
        """
        if color not in ("bgr", "rgb"):
            raise InvalidInputError(f'color must be "rgb" or "bgr"; got {color!r}')
        if resize not in ("official", "antialias"):
            raise InvalidInputError(f'resize must be "official" or "antialias"; got {resize!r}')
        size = self.input_size
        batch = []
        for index, image in enumerate(images):
            arr = np.asarray(image)
            if arr.ndim != 3 or arr.shape[-1] != 3:
                raise InvalidInputError(f"image {index} must have shape (H, W, 3); got {arr.shape}")
            if not (arr.dtype == np.uint8 or np.issubdtype(arr.dtype, np.floating)):
                raise InvalidTypeError(
                    f"image {index} must be uint8 or float on the 0–255 scale; got {arr.dtype}"
                )
            if color == "rgb":
                arr = arr[..., ::-1]
            if resize == "official" and arr.dtype == np.uint8:
                small = pil_bilinear_resize(arr, size, size)
                t = torch.from_numpy(small.astype(np.float32)).permute(2, 0, 1)
            else:
                dtype = (
                    np.float32 if resize == "antialias" else np.promote_types(arr.dtype, np.float32)
                )
                t = torch.from_numpy(np.ascontiguousarray(arr, dtype=dtype)).permute(2, 0, 1)
                if t.shape[-2:] != (size, size):
                    t = F.interpolate(
                        t[None],
                        size=(size, size),
                        mode="bilinear",
                        align_corners=False,
                        antialias=resize == "antialias",
                    )[0]
                t = t.float()
            batch.append(t)
        return torch.stack(batch).to(self.pixel_mean.device)

    @torch.no_grad()
    def predict(
        self,
        image: NDArray[Any] | Sequence[NDArray[Any]],
        *,
        color: str = "rgb",
        resize: str = "official",
        soft: bool = False,
    ) -> Prediction | list[Prediction]:
        """Perspective Field (and camera) of one image or a list of images of any sizes.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3), or sequence of them
            ``uint8`` images (or float on the 0–255 scale; sizes may differ); see
            [`preprocess`][pfields.torch.nn.perspective_net.PerspectiveNet.preprocess].
        color : {"rgb", "bgr"}, optional
            Channel order: **RGB by default**, as
            [`pfields.read_image`][pfields.read_image] returns; pass ``"bgr"`` for
            ``cv2.imread`` images (the official ``inference(img_bgr)`` takes BGR).
        resize : {"official", "antialias"}, optional
            The input resize (default: the official pipeline's, bit for bit; see
            [`preprocess`][pfields.torch.nn.perspective_net.PerspectiveNet.preprocess]).
        soft : bool, optional
            Binned heads only: decode by expectation instead of arg-max
            ([`pfields.torch.decode_up_logits`][pfields.torch.decode_up_logits]).

        Returns
        -------
        Prediction or list of Prediction
            A list when given a list.

        Notes
        -----
        Post-processing follows the official code: up vectors (decoded at the network
        resolution ``S``) are scaled by ``(W/S, H/S)``, resized bilinearly to ``(H, W)`` and
        renormalised; latitudes (bin centres in degrees, or ``sin φ`` for regression heads)
        are resized bilinearly and converted to radians. ParamNet outputs are
        ``roll, pitch, vfov = 90° × outputs[:3]``; the camera has square pixels and its
        focal length comes from the predicted vfov (centred) or FoV* and principal point
        (uncentered) — not from the official ``pred_rel_focal``, which for the centred
        versions is ``1 / (2 tan(outputs[2]))`` with ``outputs[2]`` in units of 90°, not
        radians.
        """
        single = isinstance(image, np.ndarray)
        images: list[NDArray[Any]] = [image] if isinstance(image, np.ndarray) else list(image)
        if not images:
            raise InvalidInputError("image must be an array or a non-empty list of arrays")
        was_training = self.training
        self.eval()
        try:
            x = self.preprocess(images, color=color, resize=resize)
            out = self.forward(x)
        finally:
            self.train(was_training)
        results = [
            self._postprocess(out, i, images[i].shape[0], images[i].shape[1], soft)
            for i in range(len(images))
        ]
        return results[0] if single else results

    def _postprocess(
        self, out: dict[str, Tensor], i: int, height: int, width: int, soft: bool
    ) -> Prediction:
        size = self.input_size
        confidence: NDArray[np.float32] | None = None
        if self.version.classification:
            up, conf_up = decode_up_logits(out["up"][i : i + 1], soft=soft)
            lat, conf_lat = decode_latitude_logits(out["latitude"][i : i + 1], soft=soft)
            up = up.movedim(-1, 1)  # (1, 2, S, S)
            lat = lat[:, None]
            conf = torch.sqrt(conf_up * conf_lat)[:, None]
            confidence = _resize(conf, height, width)[0, 0].clamp(0, 1).numpy()
        else:
            up = out["up"][i : i + 1]
            lat = out["latitude"][i : i + 1]
        scale = torch.tensor([width / size, height / size], dtype=up.dtype).view(1, 2, 1, 1)
        up = _resize(up * scale, height, width)[0].permute(1, 2, 0)
        norm = torch.linalg.vector_norm(up, dim=-1)
        valid = norm > 1e-6
        up = up / norm.clamp_min(1e-6)[..., None]
        lat = _resize(lat, height, width)[0, 0]
        if not self.version.classification:
            lat = torch.asin(lat.clamp(-1.0, 1.0))
        valid &= torch.isfinite(lat)
        up_np = up.numpy().astype(np.float32)
        lat_np = lat.numpy().astype(np.float32)
        valid_np = valid.numpy()
        up_np[~valid_np] = np.nan
        lat_np[~valid_np] = np.nan
        field = PerspectiveField(up_np, lat_np, valid_np)
        camera: Pinhole | None = None
        params: dict[str, float] = {}
        if self.param_net is not None:
            camera, params = camera_of_params(out["params"][i], height, width, self.version)
        return Prediction(field, confidence, camera, params)


def _resize(x: Tensor, height: int, width: int) -> Tensor:
    if x.shape[-2:] == (height, width):
        return x
    return F.interpolate(x, size=(height, width), mode="bilinear", align_corners=False)
