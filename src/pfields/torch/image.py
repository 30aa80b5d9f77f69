"""From a photo to its camera in one call: the network's Perspective Field, then a fit.

[`calibrate_image`][pfields.torch.image.calibrate_image] runs a
[`PerspectiveNet`][pfields.torch.nn.perspective_net.PerspectiveNet] (an official checkpoint,
or a network already loaded) on an image and fits a camera to the predicted field with
[`pfields.calibrate`][pfields.calibrate] — the paper's "ParamNet + Opt" when the version has a
ParamNet (its camera starts the fit), the field alone otherwise (the binned heads'
confidences weight the pixels).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration import CalibrationResult, calibrate
from ..cameras import Camera, Pinhole, dict_from_camera
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from ..io import read_image
from .nn.perspective_net import PerspectiveNet, Prediction

__all__ = ["ImageCalibration", "calibrate_image"]


@dataclasses.dataclass(frozen=True)
class ImageCalibration:
    """What [`calibrate_image`][pfields.torch.image.calibrate_image] found for one image.

    Attributes
    ----------
    prediction : Prediction
        The network's output at the image's size: ``field``, ``confidence`` (binned
        heads), ``camera`` and ``raw_params`` (ParamNet versions).
    calibration : CalibrationResult
        The fit of the camera to ``prediction.field``: camera, success, message, cost,
        covariance and standard errors.
    version : str
        The network's version (``PerspectiveNet.VERSIONS``).
    """

    prediction: Prediction
    calibration: CalibrationResult
    version: str

    @property
    def camera(self) -> Camera | None:
        """The fitted camera (``calibration.camera``), radians and pixels."""
        return self.calibration.camera

    @property
    def field(self) -> PerspectiveField:
        """The predicted Perspective Field, ``(H, W)``, radians, float32."""
        return self.prediction.field

    @property
    def stderr(self) -> dict[str, float]:
        """Standard errors of the fit (``calibration.stderr``; radians and pixels)."""
        return self.calibration.stderr

    def as_dict(self) -> dict[str, Any]:
        """Plain Python values: the version, the image size, the fit and ParamNet's guess.

        The field itself is left out (save it with [`pfields.save_field`][pfields.save_field]).
        """
        network = self.prediction.camera
        return {
            "version": self.version,
            "width": self.field.width,
            "height": self.field.height,
            "calibration": self.calibration.as_dict(),
            "network_camera": None if network is None else dict_from_camera(network),
            "raw_params": dict(self.prediction.raw_params),
        }


def _network_image(image: ArrayLike) -> NDArray[Any]:
    """An ``(H, W, 3)`` ``uint8`` or 0–255 float image for the network (RGB kept)."""
    arr = np.asarray(image)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4):
        raise InvalidInputError(
            f"image must have shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4); got {arr.shape}"
        )
    if arr.shape[2] == 1:
        arr = np.repeat(arr, 3, axis=2)
    elif arr.shape[2] == 4:
        arr = arr[..., :3]  # alpha dropped
    if arr.dtype == np.uint16:
        # the nearest 8-bit level (v / 257, halves up; 65535 → 255), so the image takes
        # the uint8 route the networks were trained on
        arr = ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif not (arr.dtype == np.uint8 or np.issubdtype(arr.dtype, np.floating)):
        raise InvalidTypeError(
            f"image must be uint8, uint16 or float on the 0–255 scale; got {arr.dtype}"
        )
    return arr


def calibrate_image(
    image: str | os.PathLike[str] | ArrayLike,
    *,
    checkpoint: str | os.PathLike[str] | PerspectiveNet,
    version: str | None = None,
    model: str = Pinhole.model,
    color: str = "rgb",
    resize: str = "official",
    **calibrate_options: Any,
) -> ImageCalibration:
    """The camera of an image: a PerspectiveNet's field, then a fit of it.

    Parameters
    ----------
    image : path-like or array_like
        An image file (read with [`pfields.read_image`][pfields.read_image], RGB) or an
        array ``(H, W)``, ``(H, W, 1)``, ``(H, W, 3)`` or ``(H, W, 4)`` — ``uint8``,
        ``uint16`` (rounded to 8 bits) or float on the 0–255 scale; grey is repeated,
        alpha dropped.
    checkpoint : path-like or PerspectiveNet
        An official checkpoint file (``cvpr2023.pth``, ``paramnet_gsv_rpf.pth``, ...;
        loaded with
        [`PerspectiveNet.from_checkpoint`][pfields.torch.nn.perspective_net.PerspectiveNet.from_checkpoint],
        nothing is downloaded), or a network already loaded (to calibrate many images with
        one load).
    version : str, optional
        The checkpoint's version when its file name is not a released one (see
        ``from_checkpoint``). Ignored for a loaded network.
    model : str, optional
        The camera model to fit (default ``"pinhole"``; any of
        [`calibratable_models`][pfields.calibration.solve.calibratable_models]).
    color : {"rgb", "bgr"}, optional
        Channel order of an array (default RGB; files are read as RGB).
    resize : {"official", "antialias"}, optional
        The network's input resize (default: the official pipeline's; see
        [`preprocess`][pfields.torch.nn.perspective_net.PerspectiveNet.preprocess]).
    **calibrate_options
        Passed to [`pfields.calibrate`][pfields.calibrate] (``loss``, ``estimate``,
        ``separate_focals``, ...). By default ``weights`` are the binned heads'
        confidences (none for regression heads) and ``initial`` is ParamNet's camera when
        the version has one and it is of ``model`` (a pinhole).

    Returns
    -------
    ImageCalibration
        ``.camera`` (the fit), ``.field`` (the prediction), ``.stderr``, and the full
        ``.prediction`` and ``.calibration``.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For an image of the wrong shape or type, or an unknown option.
    FileFormatError
        For an image or checkpoint file that cannot be read.

    Examples
    --------
    With the released weights (a local file)::

        result = pft.calibrate_image("photo.jpg", checkpoint="paramnet_gsv_rpf.pth")
        result.camera, result.stderr["roll"]
    """
    if isinstance(checkpoint, PerspectiveNet):
        net = checkpoint
    elif isinstance(checkpoint, str | os.PathLike):
        net = PerspectiveNet.from_checkpoint(checkpoint, version=version)
    else:
        raise InvalidTypeError(
            "checkpoint must be a checkpoint file or a PerspectiveNet; "
            f"got {type(checkpoint).__name__}"
        )
    if isinstance(image, str | os.PathLike):
        array = _network_image(read_image(image))
        if color != "rgb":
            raise InvalidInputError(f'color must be "rgb" for an image file; got {color!r}')
    else:
        array = _network_image(image)
    prediction = net.predict(array, color=color, resize=resize)
    assert isinstance(prediction, Prediction)
    options = dict(calibrate_options)
    options.setdefault("weights", prediction.confidence)
    if prediction.camera is not None and prediction.camera.model == model:
        options.setdefault("initial", prediction.camera)
    calibration = calibrate(prediction.field, model, **options)
    return ImageCalibration(prediction, calibration, net.version.name)
