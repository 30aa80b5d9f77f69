"""Sequences of transforms."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import as_list
from ..cameras import Camera
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from ._base import Size, Transform

__all__ = ["Compose"]


@dataclasses.dataclass(frozen=True, init=False)
class Compose(Transform):
    """Apply transforms in order: ``Compose([a, b])`` is ``a`` then ``b``.

    Parameters
    ----------
    transforms : iterable of Transform
        Applied first to last; nested compositions are flattened. Each step learns its
        input size from the previous step's output size when that is known.
    input_size : (int, int), optional
        ``(W, H)`` of the input.

    Notes
    -----
    ``Compose([a, b]).matrix == b.matrix @ a.matrix``. Images, fields and cameras go
    through every step in turn (each resampling step interpolates once; compose the
    matrices into one [`Homography`][pfields.transforms.Homography] yourself to resample only once).

    Examples
    --------
    >>> from pfields.transforms import Compose, Crop, HFlip, Resize
    >>> t = Compose([Crop(40, 10, 320, 240), Resize(160, 120), HFlip()])
    >>> t.output_size
    (160, 120)
    """

    transforms: tuple[Transform, ...]
    _any_namespace = True  # each step takes the field as its own field method does

    def __init__(self, transforms: Iterable[Transform], *, input_size: Size | None = None):
        if isinstance(transforms, Transform):
            raise InvalidTypeError("transforms must be a sequence of transforms; got one transform")
        flat: list[Transform] = []
        for t in as_list("transforms", transforms):
            if isinstance(t, Compose):
                flat.extend(t.transforms)
            elif isinstance(t, Transform):
                flat.append(t)
            else:
                raise InvalidTypeError(
                    f"transforms must hold pfields transforms; got {type(t).__name__}"
                )
        object.__setattr__(self, "transforms", tuple(flat))
        object.__setattr__(self, "input_size", input_size)
        self.__post_init__()

    def _validate(self) -> None:
        steps = []
        if self.input_size is None and self.transforms:
            # A first step that knows its input size binds the whole composition.
            object.__setattr__(self, "input_size", self.transforms[0].input_size)
        size = self.input_size
        for t in self.transforms:
            if size is not None:
                t = t.bind(*size)
            steps.append(t)
            size = t._output_size(size)
        object.__setattr__(self, "transforms", tuple(steps))

    @property
    def exact(self) -> bool:  # type: ignore[override]
        """True when every step is exact."""
        return all(t.exact for t in self.transforms)

    def bind(self, width: int, height: int) -> Transform:
        """Bind to an input of ``width × height`` pixels (binds every step)."""
        if self.input_size is not None:
            return super().bind(width, height)
        first = Compose(self.transforms, input_size=(width, height))
        return first

    def _output_size(self, size: Size | None) -> Size | None:
        for t in self.transforms:
            size = t._output_size(size)
        return size

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        m = np.eye(3)
        for t in self.transforms:
            step = t._matrix(size)
            if step is None:
                return None
            m = step @ m
            size = t._output_size(size)
        return m

    def _image(
        self, image: NDArray[Any], interpolation: str, border: str, border_value: Any
    ) -> NDArray[Any]:
        out = image.copy() if not self.transforms else image
        for t in self.transforms:
            out = t._bound(out.shape[1], out.shape[0])._image(
                out, interpolation, border, border_value
            )
        return out

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        out = field
        for t in self.transforms:
            out = t.field(out)
        return out

    def _camera(self, camera: Camera) -> Camera:
        out = camera
        for t in self.transforms:
            out = t.camera(out)
        return out

    def _inverse(self) -> Transform:
        if self.input_size is None and any(t.input_size is None for t in self.transforms):
            try:
                return Compose([t.inverse() for t in reversed(self.transforms)])
            except InvalidInputError as error:
                raise self._needs_size("inverse()") from error
        return Compose([t.inverse() for t in reversed(self.transforms)])

    @property
    def steps(self) -> tuple[Transform, ...]:
        """The transforms applied, in order (bound when the input size is known)."""
        return self.transforms
