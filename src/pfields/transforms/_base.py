"""The transform interface and the helpers every transform shares."""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._backend import is_numpy, namespace, requires_grad, to_numpy
from .._checks import check_image, check_image_size, check_pair, is_choice, points
from .._opencv import opencv
from ..cameras import Camera, check_camera
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, check_field

__all__ = ["Border", "Interpolation", "Size", "Transform"]

Size = tuple[int, int]
Interpolation = Literal["nearest", "linear", "cubic", "area", "lanczos"]
Border = Literal["constant", "replicate", "reflect", "reflect101", "wrap"]
FloatArray = NDArray[np.floating[Any]]

_INTERPOLATIONS = ("nearest", "linear", "cubic", "area", "lanczos")
_BORDERS = ("constant", "replicate", "reflect", "reflect101", "wrap")

#: OpenCV, imported on first use (``import pfields`` stays light), with one message if missing.
cv2_module = opencv


@dataclasses.dataclass(frozen=True)
class Transform(abc.ABC):
    """A geometric image transform that moves image, field, camera and points together.

    Every transform maps pixel coordinates of its input image (pfields convention:
    pixel centres at ``+0.5``, the image is ``[0, W] × [0, H]``) to those of its output
    image by the 3×3 [`matrix`][pfields.transforms._base.Transform.matrix]. Transforms whose matrix
    or output size depend on
    the input size (flips, rotations by 90°, resizes, rotations about the centre) learn
    it from the image, field or camera they are applied to, or from
    [`bind`][pfields.transforms._base.Transform.bind].

    Attributes
    ----------
    input_size : (int, int) or None
        ``(width, height)`` of the input image, when bound.
    exact : bool
        True for transforms that only move pixels (no interpolation): their fields are
        equal to the transformed camera's field to float precision.
    """

    exact: ClassVar[bool] = False
    #: ``_field`` takes fields of any array namespace (else they go through the host).
    _any_namespace: ClassVar[bool] = False

    input_size: Size | None = dataclasses.field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        if self.input_size is not None:
            size = check_input_size(self.input_size)
            object.__setattr__(self, "input_size", size)
        self._validate()

    def _validate(self) -> None:  # noqa: B027 - optional hook
        """Check the parameters against the input size (when known)."""

    # -- sizes and matrices ----------------------------------------------------------------

    def bind(self, width: int, height: int) -> Transform:
        """Bind to an input image of ``width × height`` pixels.

        Parameters
        ----------
        width, height : int
            Input size in pixels.

        Returns
        -------
        Transform
            A copy with ``input_size`` set; parameters are checked against it.

        Raises
        ------
        InvalidInputError
            If the transform is already bound to another size, or its parameters do not
            fit the size (e.g. a crop box outside the image).
        """
        size = check_image_size(width, height)
        if self.input_size is not None:
            if self.input_size != size:
                raise InvalidInputError(
                    f"{type(self).__name__} is bound to input size {_fmt(self.input_size)}; "
                    f"got an input of {_fmt(size)}"
                )
            return self
        return dataclasses.replace(self, input_size=size)

    @property
    def output_size(self) -> Size:
        """``(width, height)`` of the output image in pixels.

        Raises
        ------
        InvalidInputError
            When it depends on an input size the transform does not know yet.
        """
        out = self._output_size(self.input_size)
        if out is None:
            raise self._needs_size("output_size")
        return out

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3×3 homogeneous map from input to output pixel coordinates (centres ``+0.5``).

        Raises
        ------
        InvalidInputError
            When it depends on an input size the transform does not know yet.
        """
        m = self._matrix(self.input_size)
        if m is None:
            raise self._needs_size("matrix")
        out: NDArray[np.float64] = np.array(m, dtype=np.float64)
        return out

    def _needs_size(self, what: str) -> InvalidInputError:
        return InvalidInputError(
            f"{type(self).__name__}.{what} depends on the input image size, which is not "
            f"known; use .bind(width, height) or apply it to an image, field or camera"
        )

    @abc.abstractmethod
    def _output_size(self, size: Size | None) -> Size | None:
        """Output size for an input of ``size`` (None: unknown)."""

    @abc.abstractmethod
    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        """Matrix for an input of ``size`` (None: unknown)."""

    def _bound(self, width: int, height: int) -> Transform:
        if self.input_size == (width, height):
            return self
        if self.input_size is not None:
            raise InvalidInputError(
                f"{type(self).__name__} is bound to input size {_fmt(self.input_size)}; "
                f"got an input of {_fmt((width, height))}"
            )
        return self.bind(width, height)

    # -- the public operations --------------------------------------------------------------

    def points(self, xy: ArrayLike) -> FloatArray:
        """Map pixel coordinates from the input to the output image.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Pixel coordinates (centres at ``+0.5``) in the input image.

        Returns
        -------
        ndarray, shape (..., 2)
            Coordinates in the output image; dtype follows ``xy`` (integers become
            float64). Points the map sends beyond the line at infinity are NaN.
        """
        p = points("xy", xy, 2)
        return apply_matrix(self.matrix, p)

    def image(
        self,
        image: ArrayLike,
        *,
        interpolation: Interpolation = "linear",
        border: Border = "constant",
        border_value: float | tuple[float, ...] = 0.0,
    ) -> NDArray[Any]:
        """Transform an image.

        Parameters
        ----------
        image : ndarray, shape (H, W) or (H, W, C)
            ``uint8``, ``uint16``, ``float32`` or ``float64``.
        interpolation : {"nearest", "linear", "cubic", "area", "lanczos"}, optional
            OpenCV interpolation of the resampling transforms ("area" only for
            [`Resize`][pfields.transforms.Resize]); exact transforms move pixels and ignore it.
        border : {"constant", "replicate", "reflect", "reflect101", "wrap"}, optional
            How pixels that map outside the input are filled (warps only).
        border_value : float or tuple of float, optional
            Fill value for ``border="constant"``.

        Returns
        -------
        ndarray, shape (H', W') or (H', W', C)
            Same dtype and channels; a new array.
        """
        img = check_image("image", image)
        check_interpolation(interpolation)
        check_border(border)
        border_values(border_value, 1 if img.ndim == 2 else img.shape[2])
        bound = self._bound(img.shape[1], img.shape[0])
        return bound._image(img, interpolation, border, border_value)

    def field(self, field: PerspectiveField) -> PerspectiveField:
        """Transform a Perspective Field, shape ``(..., H, W)``.

        Parameters
        ----------
        field : PerspectiveField
            ``up (..., H, W, 2)``, ``latitude (..., H, W)``; float32 stays float32.

        Returns
        -------
        PerspectiveField
            ``(..., H', W')``. Exact transforms move pixels and rotate up vectors;
            resampling transforms interpolate (see [`Homography`][pfields.transforms.Homography]).
            Arrays of the field's namespace and device: exact transforms move torch (or
            other array-API) fields where they are, keeping their autograd graph;
            resampling ones run OpenCV on a host copy and return the result on the
            field's device.

        Raises
        ------
        InvalidInputError
            For a resampling transform of a field that records gradients (OpenCV's
            interpolation is not differentiable: the graph would be cut silently).
        """
        check_field(field)
        if len(field.shape) < 2:
            raise InvalidInputError(
                f"field must have shape (..., H, W) over an image; got shape {field.shape}"
            )
        bound = self._bound(field.width, field.height)
        if bound._any_namespace or is_numpy(namespace(field.up)):
            return bound._field(field)
        return _on_the_host(bound, field)

    def camera(self, camera: Camera) -> Camera:
        """The camera that sees the transformed image.

        Parameters
        ----------
        camera : Camera
            Camera of the input image, or a batch of cameras (``pfields.stack``).

        Returns
        -------
        Camera
            Its ``perspective_field`` equals ``self.field(perspective_field(camera))``
            (exactly for exact transforms, to interpolation accuracy otherwise). For a
            batch, the batch of the transformed cameras (item ``i`` equal to transforming
            ``camera[i]``; the parameters' namespace and autograd graph kept); a model rule
            that does not hold for every camera of the batch makes the batch ``Warped``.
        """
        check_camera(camera)
        bound = self._bound(camera.width, camera.height)
        return bound._camera(camera)

    def inverse(self) -> Transform:
        """The transform that undoes this one (points exactly, fields up to resampling).

        Raises
        ------
        InvalidInputError
            When the inverse needs an input size the transform does not know.
        """
        return self._inverse()

    # -- per-transform kernels (bound transforms, validated input) ----------------------

    @abc.abstractmethod
    def _image(
        self,
        image: NDArray[Any],
        interpolation: str,
        border: str,
        border_value: float | tuple[float, ...],
    ) -> NDArray[Any]: ...

    @abc.abstractmethod
    def _field(self, field: PerspectiveField) -> PerspectiveField: ...

    @abc.abstractmethod
    def _camera(self, camera: Camera) -> Camera: ...

    @abc.abstractmethod
    def _inverse(self) -> Transform: ...

    @property
    def steps(self) -> tuple[Transform, ...]:
        """The primitive transforms this one applies, in order (bound when possible)."""
        return (self,)


# -- helpers -----------------------------------------------------------------------------


def _on_the_host(transform: Transform, field: PerspectiveField) -> PerspectiveField:
    """``transform._field`` of a field of another namespace, through a NumPy copy."""
    if requires_grad(field.up) or requires_grad(field.latitude):
        raise InvalidInputError(
            f"{type(transform).__name__} resamples fields with OpenCV, which is not "
            "differentiable: the field records gradients (detach it first, or use an exact "
            "transform: Crop, HFlip, VFlip, Rot90)"
        )
    xp = namespace(field.up)
    device = getattr(field.up, "device", "cpu")
    host = PerspectiveField.unchecked(
        to_numpy(field.up), to_numpy(field.latitude), to_numpy(field.valid)
    )
    out = transform._field(host)
    up, latitude, valid = (
        xp.asarray(np.ascontiguousarray(a), device=device)
        for a in (out.up, out.latitude, out.valid)
    )
    return PerspectiveField.unchecked(up, latitude, valid)


def _fmt(size: Size) -> str:
    return f"{size[0]}×{size[1]}"


def check_input_size(value: object) -> Size:
    width, height = check_pair("input_size (width, height)", value)
    return check_image_size(width, height, ("input width", "input height"))


def require(size: Size | None, transform: Transform, what: str) -> Size:
    """``size``, or the error saying the transform needs its input size for ``what``."""
    if size is None:
        raise transform._needs_size(what)
    return size


def translation(dx: float, dy: float) -> NDArray[np.float64]:
    """The 3×3 matrix of ``(x, y) → (x + dx, y + dy)``."""
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])


def apply_matrix(m: NDArray[np.float64], p: FloatArray) -> FloatArray:
    """Apply a 3×3 homogeneous map to points ``p (..., 2)``; dtype follows ``p``."""
    x = p[..., 0].astype(np.float64)
    y = p[..., 1].astype(np.float64)
    with np.errstate(all="ignore"):  # non-finite input gives non-finite output
        u = m[0, 0] * x + m[0, 1] * y + m[0, 2]
        v = m[1, 0] * x + m[1, 1] * y + m[1, 2]
        if m[2, 0] == 0 and m[2, 1] == 0 and m[2, 2] == 1:
            out = np.stack([u, v], axis=-1)
        else:
            w = m[2, 0] * x + m[2, 1] * y + m[2, 2]
            out = np.stack([u / w, v / w], axis=-1)
            out[~(w > 0)] = np.nan
        return out.astype(p.dtype, copy=False)


def check_interpolation(value: object) -> str:
    """Validate an interpolation name."""
    if not is_choice(value, _INTERPOLATIONS):
        raise InvalidInputError(f"interpolation must be one of {_INTERPOLATIONS}; got {value!r}")
    return str(value)


def check_border(value: object) -> str:
    """Validate a border name."""
    if not is_choice(value, _BORDERS):
        raise InvalidInputError(f"border must be one of {_BORDERS}; got {value!r}")
    return str(value)


def cv2_interpolation(name: str, *, resize: bool) -> int:
    """OpenCV's flag for an interpolation name."""
    cv2 = cv2_module()
    if name == "area" and not resize:
        raise InvalidInputError("interpolation='area' is only available for Resize")
    flags = {
        "nearest": cv2.INTER_NEAREST_EXACT if resize else cv2.INTER_NEAREST,
        "linear": cv2.INTER_LINEAR,
        "cubic": cv2.INTER_CUBIC,
        "area": cv2.INTER_AREA,
        "lanczos": cv2.INTER_LANCZOS4,
    }
    return int(flags[name])


def cv2_border(name: str) -> int:
    """OpenCV's flag for a border name."""
    cv2 = cv2_module()
    flags = {
        "constant": cv2.BORDER_CONSTANT,
        "replicate": cv2.BORDER_REPLICATE,
        "reflect": cv2.BORDER_REFLECT,
        "reflect101": cv2.BORDER_REFLECT_101,
        "wrap": cv2.BORDER_WRAP,
    }
    return int(flags[name])


def to_opencv(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """The same map in OpenCV pixel coordinates (integer centres): ``x_cv = x − 0.5``."""
    out: NDArray[np.float64] = translation(-0.5, -0.5) @ m @ translation(0.5, 0.5)
    return out


def per_channel_chunks(
    image: NDArray[Any], function: Any, *, max_channels: int = 4
) -> NDArray[Any]:
    """Apply an OpenCV function to an image, four channels at a time.

    ``function(chunk, first_channel)`` gets contiguous chunks of at most
    ``max_channels`` channels and the index of their first channel.
    """
    if image.ndim == 2 or image.shape[2] <= max_channels:
        out = function(np.ascontiguousarray(image), 0)
        if image.ndim == 3 and out.ndim == 2:
            out = out[..., None]
        return np.asarray(out)
    parts = []
    for c0 in range(0, image.shape[2], max_channels):
        part = function(np.ascontiguousarray(image[..., c0 : c0 + max_channels]), c0)
        parts.append(part[..., None] if part.ndim == 2 else part)
    return np.concatenate(parts, axis=-1)


def _fill_value(value: object) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise InvalidTypeError(f"border_value must be a number; got {type(value).__name__}")
    if isinstance(value, complex | np.complexfloating):
        raise InvalidTypeError(f"border_value must be a real number; got {value!r}")
    try:
        return float(value)
    except OverflowError as error:
        raise InvalidInputError(f"border_value is too large for a float; got {value!r}") from error


def border_values(value: object, channels: int) -> tuple[float, ...]:
    """One fill value per channel, from a number or a sequence of ``channels`` numbers."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, tuple | list | np.ndarray):
        values = tuple(_fill_value(v) for v in np.asarray(value, dtype=object).ravel())
        if len(values) == 1:
            return values * channels
        if len(values) != channels:
            raise InvalidInputError(
                f"border_value must be a number or {channels} numbers (one per channel); "
                f"got {value!r}"
            )
        return values
    return (_fill_value(value),) * channels


def opencv_scalar(values: tuple[float, ...], first: int) -> tuple[float, float, float, float]:
    """OpenCV's 4-tuple border value for the chunk of channels starting at ``first``."""
    chunk = (*values[first : first + 4], 0.0, 0.0, 0.0, 0.0)
    return (chunk[0], chunk[1], chunk[2], chunk[3])
