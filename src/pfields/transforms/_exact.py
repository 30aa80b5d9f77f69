"""Transforms that only move pixels: crops, flips and rotations by 90°."""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import namespace
from .._checks import whole_number
from ..cameras import Camera
from ..errors import InvalidInputError
from ..fields import PerspectiveField
from ..limits import MAX_SIZE
from ._base import Size, Transform, cv2_module, require, translation

__all__ = ["Crop", "HFlip", "Rot90", "VFlip"]


def _integer(name: str, value: Any, *, positive: bool) -> int:
    out = whole_number(value)
    if out is None:
        raise InvalidInputError(
            f"{name} must be a whole number of pixels (crops do not interpolate); got {value!r}"
            " — use Homography or Resize for sub-pixel boxes"
        )
    low = 1 if positive else 0
    if not low <= out <= MAX_SIZE:
        raise InvalidInputError(f"{name} must lie in [{low}, {MAX_SIZE}] pixels; got {out}")
    return out


def _cv2_move(array: NDArray[Any], operation: Any) -> NDArray[Any]:
    """Flip or rotate an (H, W) or (H, W, C) array with OpenCV (bool via uint8)."""
    if array.dtype == np.bool_:
        out: NDArray[Any] = operation(np.ascontiguousarray(array).view(np.uint8)).view(np.bool_)
    else:
        out = operation(np.ascontiguousarray(array))
    if array.ndim == 3 and out.ndim == 2:
        out = out[..., None]
    return out


def _moved_field(
    field: PerspectiveField, operation: Any, *, conjugate: bool, factor: complex
) -> PerspectiveField:
    """A 2-D field moved by an OpenCV flip or rotation, its up vectors turned with it.

    The up vector ``(ux, uy)`` is the complex number ``z = ux + i·uy``: a left–right
    mirror is ``z → −z̄``, a top–bottom mirror ``z → z̄`` and ``k`` quarter turns
    counter-clockwise ``z → (−i)^k · z``; computed in place on a complex view.
    """
    up = _cv2_move(field.up, operation)
    z = up.view(np.complex64 if up.dtype == np.float32 else np.complex128)
    if conjugate:
        np.conjugate(z, out=z)
    if factor != 1:
        z *= factor
    return PerspectiveField.unchecked(
        up, _cv2_move(field.latitude, operation), _cv2_move(field.valid, operation)
    )


def _field(
    field: PerspectiveField, up: NDArray[Any], latitude: NDArray[Any], valid: NDArray[np.bool_]
) -> PerspectiveField:
    """Wrap moved arrays (NumPy: contiguous copies, read-only; others as they are)."""
    del field
    if isinstance(up, np.ndarray):
        up, latitude, valid = (np.ascontiguousarray(a) for a in (up, latitude, valid))
    return PerspectiveField.unchecked(up, latitude, valid)


def _signs(up: Any, sx: float, sy: float) -> Any:
    """``(sx, sy)`` as an array of ``up``'s namespace, dtype and device (to scale up vectors)."""
    if isinstance(up, np.ndarray):
        return np.array([sx, sy], dtype=up.dtype)
    xp = namespace(up)
    return xp.asarray([sx, sy], dtype=up.dtype, device=getattr(up, "device", "cpu"))


def _flip(x: Any, axis: int) -> Any:
    """``x`` reversed along ``axis`` (a view for NumPy, ``flip`` of its namespace otherwise)."""
    if isinstance(x, np.ndarray):
        return np.flip(x, axis=axis)
    return namespace(x).flip(x, axis=axis)


def _rot90(x: Any, k: int, rows: int, cols: int) -> Any:
    """``numpy.rot90(x, k, axes=(rows, cols))`` in ``x``'s namespace (``k`` in 0..3)."""
    if isinstance(x, np.ndarray):
        return np.rot90(x, k, axes=(rows, cols))
    xp = namespace(x)
    order = list(range(x.ndim))
    order[rows], order[cols] = order[cols], order[rows]
    if k == 1:
        return xp.permute_dims(xp.flip(x, axis=cols), tuple(order))
    if k == 2:
        return xp.flip(xp.flip(x, axis=rows), axis=cols)
    if k == 3:
        return xp.flip(xp.permute_dims(x, tuple(order)), axis=cols)
    return x


@dataclasses.dataclass(frozen=True)
class Crop(Transform):
    """Cut the box ``[x0, x0 + width) × [y0, y0 + height)`` (whole pixels) out of the image.

    Parameters
    ----------
    x0, y0 : int
        Top-left corner of the box in pixels (column and row of its first pixel).
    width, height : int
        Size of the box in pixels, ``> 0``.
    input_size : (int, int), optional
        ``(W, H)`` of the input; the box must lie inside ``[0, W] × [0, H]``.

    Notes
    -----
    Matrix ``(x, y) → (x − x0, y − y0)``. Cameras follow their model's crop rule
    (models with a principal point keep their model with ``cx − x0, cy − y0``); others
    become [`Warped`][pfields.cameras.Warped] (a Warped camera composes the translation
    into its homography). Exact: fields are sliced.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60)
    >>> Crop(8, 4, 32, 24).camera(cam).cx
    24.0
    """

    exact = True
    _any_namespace = True

    x0: int
    y0: int
    width: int
    height: int

    def _validate(self) -> None:
        values = {
            "x0": _integer("x0", self.x0, positive=False),
            "y0": _integer("y0", self.y0, positive=False),
            "width": _integer("width", self.width, positive=True),
            "height": _integer("height", self.height, positive=True),
        }
        for name, value in values.items():
            object.__setattr__(self, name, value)
        if self.input_size is not None:
            w, h = self.input_size
            if self.x0 + self.width > w or self.y0 + self.height > h:
                raise InvalidInputError(
                    f"crop box x ∈ [{self.x0}, {self.x0 + self.width}), "
                    f"y ∈ [{self.y0}, {self.y0 + self.height}) must lie inside the "
                    f"{w}×{h} image"
                )

    @property
    def box(self) -> tuple[int, int, int, int]:
        """``(x0, y0, width, height)``."""
        return (self.x0, self.y0, self.width, self.height)

    def _output_size(self, size: Size | None) -> Size:
        return (self.width, self.height)

    def _matrix(self, size: Size | None) -> NDArray[np.float64]:
        return translation(-self.x0, -self.y0)

    def _image(self, image: NDArray[Any], *args: Any) -> NDArray[Any]:
        out: NDArray[Any] = image[
            self.y0 : self.y0 + self.height, self.x0 : self.x0 + self.width
        ].copy()
        return out

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        rows = slice(self.y0, self.y0 + self.height)
        cols = slice(self.x0, self.x0 + self.width)
        return _field(
            field,
            field.up[..., rows, cols, :],
            field.latitude[..., rows, cols],
            field.valid[..., rows, cols],
        )

    def _camera(self, camera: Camera) -> Camera:
        out = camera._crop(self.x0, self.y0, self.width, self.height)
        if out is None:
            out = camera._warp(self._matrix(None), self.width, self.height)
        return out

    def _inverse(self) -> Transform:
        from ._warps import Homography

        w, h = require(self.input_size, self, "inverse()")
        return Homography(translation(self.x0, self.y0), w, h, input_size=self.output_size)


@dataclasses.dataclass(frozen=True)
class HFlip(Transform):
    """Mirror the image left–right: ``(x, y) → (W − x, y)``.

    Notes
    -----
    Fields are mirrored and ``ux → −ux``. Cameras of mirror-symmetric models (pinhole,
    unified, equirectangular) keep their model with ``cx → W − cx`` and ``roll → −roll``
    (the mirror image of a camera rolled left is rolled right); other cameras compose the
    flip as a [`Warped`][pfields.cameras.Warped] camera.
    """

    exact = True
    _any_namespace = True

    def _output_size(self, size: Size | None) -> Size | None:
        return size

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        if size is None:
            return None
        return np.array([[-1.0, 0.0, size[0]], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

    def _image(self, image: NDArray[Any], *args: Any) -> NDArray[Any]:
        out: NDArray[Any] = image[:, ::-1].copy()
        return out

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        if len(field.shape) == 2 and isinstance(field.up, np.ndarray):
            return _moved_field(field, lambda a: cv2_module().flip(a, 1), conjugate=True, factor=-1)
        up = _flip(field.up, -2) * _signs(field.up, -1.0, 1.0)
        return _field(field, up, _flip(field.latitude, -1), _flip(field.valid, -1))

    def _camera(self, camera: Camera) -> Camera:
        out = camera._hflip()
        if out is None:
            m = self._matrix((camera.width, camera.height))
            assert m is not None
            out = camera._warp(m, camera.width, camera.height)
        return out

    def _inverse(self) -> Transform:
        return self


@dataclasses.dataclass(frozen=True)
class VFlip(Transform):
    """Mirror the image top–bottom: ``(x, y) → (x, H − y)``.

    Notes
    -----
    Fields are mirrored and ``uy → −uy``. Cameras of mirror-symmetric models keep their
    model with ``cy → H − cy`` and ``roll → π − roll`` (wrapped into ``[-π, π]``; the
    upside-down image has ``|roll| > π/2``); other cameras compose the flip as a
    [`Warped`][pfields.cameras.Warped] camera.
    """

    exact = True
    _any_namespace = True

    def _output_size(self, size: Size | None) -> Size | None:
        return size

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        if size is None:
            return None
        return np.array([[1.0, 0.0, 0.0], [0.0, -1.0, size[1]], [0.0, 0.0, 1.0]])

    def _image(self, image: NDArray[Any], *args: Any) -> NDArray[Any]:
        out: NDArray[Any] = image[::-1].copy()
        return out

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        if len(field.shape) == 2 and isinstance(field.up, np.ndarray):
            return _moved_field(field, lambda a: cv2_module().flip(a, 0), conjugate=True, factor=1)
        up = _flip(field.up, -3) * _signs(field.up, 1.0, -1.0)
        return _field(field, up, _flip(field.latitude, -2), _flip(field.valid, -2))

    def _camera(self, camera: Camera) -> Camera:
        out = camera._vflip()
        if out is None:
            m = self._matrix((camera.width, camera.height))
            assert m is not None
            out = camera._warp(m, camera.width, camera.height)
        return out

    def _inverse(self) -> Transform:
        return self


@dataclasses.dataclass(frozen=True)
class Rot90(Transform):
    """Rotate the image by ``k`` quarter turns counter-clockwise, like ``numpy.rot90``.

    Parameters
    ----------
    k : int
        Number of quarter turns; ``k = 1`` maps ``(x, y) → (y, W − x)`` and the output
        is ``H × W``. Any integer (taken modulo 4).

    Notes
    -----
    Up vectors turn with the image: ``k = 1`` maps ``(ux, uy) → (uy, −ux)``. Cameras of
    models that commute with a quarter turn (pinhole, unified) keep their model
    (``k = 1``: ``fx ↔ fy``, ``(cx, cy) → (cy, W − cx)``, ``roll → roll + π/2``, wrapped
    into ``[-π, π]``). An equirectangular camera turned by 90° is no longer
    equirectangular: it becomes a [`Warped`][pfields.cameras.Warped].
    """

    exact = True
    _any_namespace = True

    k: int = 1

    def _validate(self) -> None:
        k: Any = self.k
        if isinstance(k, bool | np.bool_) or not isinstance(k, numbers.Integral | np.integer):
            raise InvalidInputError(f"k must be an integer number of quarter turns; got {self.k!r}")
        object.__setattr__(self, "k", int(self.k))

    @property
    def turns(self) -> int:
        """``k`` modulo 4."""
        return self.k % 4

    def _output_size(self, size: Size | None) -> Size | None:
        if size is None:
            return None
        return size if self.turns % 2 == 0 else (size[1], size[0])

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        if size is None:
            return None
        m = np.eye(3)
        w, h = size
        for _ in range(self.turns):
            m = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, w], [0.0, 0.0, 1.0]]) @ m
            w, h = h, w
        return m

    def _image(self, image: NDArray[Any], *args: Any) -> NDArray[Any]:
        return np.ascontiguousarray(np.rot90(image, self.turns, axes=(0, 1)))

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        k = self.turns
        if len(field.shape) == 2 and k and isinstance(field.up, np.ndarray):
            cv2 = cv2_module()
            code = [
                cv2.ROTATE_90_COUNTERCLOCKWISE,
                cv2.ROTATE_180,
                cv2.ROTATE_90_CLOCKWISE,
            ][k - 1]
            return _moved_field(
                field, lambda a: cv2.rotate(a, code), conjugate=False, factor=(1, -1j, -1, 1j)[k]
            )
        nd = len(field.shape)
        up = _rot90(field.up, k, nd - 2, nd - 1)
        ux, uy = up[..., 0], up[..., 1]
        turned = [(ux, uy), (uy, -ux), (-ux, -uy), (-uy, ux)][k]
        stacked = np.stack(turned, axis=-1) if isinstance(up, np.ndarray) else None
        if stacked is None:
            stacked = namespace(up).stack(turned, axis=-1)
        return _field(
            field,
            stacked,
            _rot90(field.latitude, k, nd - 2, nd - 1),
            _rot90(field.valid, k, nd - 2, nd - 1),
        )

    def _camera(self, camera: Camera) -> Camera:
        out = camera
        for _ in range(self.turns):
            turned = out._rot90()
            if turned is None:  # the model does not keep quarter turns: warp once
                size = (camera.width, camera.height)
                m = self._matrix(size)
                assert m is not None
                w, h = self._output_size(size) or size
                return camera._warp(m, w, h)
            out = turned
        return out

    def _inverse(self) -> Transform:
        out = self._output_size(self.input_size)
        return Rot90(-self.k % 4, input_size=out)
