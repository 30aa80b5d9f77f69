"""The camera interface shared by every model."""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_angle, check_finite, check_positive, check_size, points
from .rotation import up_direction

__all__ = ["Camera"]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
Array = NDArray[np.float64]

#: Largest accepted ``|roll|`` in radians (rolls beyond ±π are allowed, e.g. after a flip).
ROLL_LIMIT = 2 * math.pi


class Camera(abc.ABC):
    """Intrinsics plus orientation to gravity (roll, pitch) of one image.

    Every model is an immutable dataclass in pixel units with the conventions of
    :mod:`pfields.conventions`. Subclasses implement the private kernels ``_project``,
    ``_unproject`` and (for the closed-form field path) ``_differential``.
    """

    #: Model name used in files and by :func:`pfields.cameras.camera_from_dict`.
    model: ClassVar[str]

    width: int
    height: int

    @property
    @abc.abstractmethod
    def roll(self) -> float:
        """Roll in radians; ``> 0`` tilts the up vectors to the image left."""

    @property
    @abc.abstractmethod
    def pitch(self) -> float:
        """Pitch in radians; ``> 0`` looks up."""

    @property
    def up_direction(self) -> NDArray[np.float64]:
        """World up in the camera frame, shape (3,): ``(-sin r cos p, -cos r cos p, sin p)``."""
        return up_direction(self.roll, self.pitch)

    def project(self, points_3d: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Project 3-D points or directions in camera axes to pixels.

        Parameters
        ----------
        points_3d : array_like, shape (..., 3)
            Points in the camera frame (x right, y down, z forward); only their
            direction matters.

        Returns
        -------
        xy : ndarray, shape (..., 2)
            Pixel coordinates, pixel centres at ``+0.5``; NaN where not valid. The dtype
            follows the input (float32 stays float32, integers become float64).
        valid : ndarray of bool, shape (...)
            Where the model can project the point.
        """
        s = points("points_3d", points_3d, 3)
        with np.errstate(all="ignore"):
            xy, valid = self._project(s.astype(np.float64, copy=False))
        return _finish(xy, valid, s.dtype)

    def unproject(self, xy: ArrayLike) -> tuple[FloatArray, BoolArray]:
        """Unit viewing rays through pixel positions.

        Parameters
        ----------
        xy : array_like, shape (..., 2)
            Pixel coordinates, pixel centres at ``+0.5``.

        Returns
        -------
        rays : ndarray, shape (..., 3)
            Unit rays in the camera frame; NaN where not valid. dtype follows ``xy``.
        valid : ndarray of bool, shape (...)
            Where the model can unproject the pixel (inside a fisheye's image circle,
            before the unified model's fold, ...).
        """
        p = points("xy", xy, 2)
        with np.errstate(all="ignore"):
            rays, valid = self._unproject(p.astype(np.float64, copy=False))
        return _finish(rays, valid, p.dtype)

    def replace(self, **changes: Any) -> Camera:
        """Return a copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    # -- private kernels: float64 components in, no validation --------------------------
    # The component kernels (``*_c``) are what subclasses implement; the array forms
    # below wrap them for callers holding ``(..., 2)`` / ``(..., 3)`` arrays.

    @abc.abstractmethod
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        """Project points ``(sx, sy, sz)`` (any length); return x, y and valid."""

    @abc.abstractmethod
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        """Unit rays ``(rx, ry, rz)`` through pixels ``(x, y)``, and valid."""

    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        """Derivative ``(dx, dy)`` of the projection along a tangent ``t ⊥ s``.

        ``s`` is the unit ray of pixel ``(x, y)``. Models without an analytic derivative
        leave this unimplemented; their fields then come from the finite-difference path.
        """
        raise NotImplementedError

    def _project_near_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray]:
        """Project ``s`` to the representative pixel nearest to ``(x, y)``.

        Equal to :meth:`_project_c` except for models with a periodic coordinate
        (equirectangular longitude), whose projection is defined up to a period.
        """
        return self._project_c(sx, sy, sz)

    @property
    def _has_differential(self) -> bool:
        return type(self)._differential_c is not Camera._differential_c

    def _project(self, s: Array) -> tuple[Array, BoolArray]:
        """Array form of :meth:`_project_c`: ``s (..., 3)`` to ``xy (..., 2)``."""
        x, y, valid = self._project_c(s[..., 0], s[..., 1], s[..., 2])
        return np.stack([x, y], axis=-1), valid

    def _unproject(self, xy: Array) -> tuple[Array, BoolArray]:
        """Array form of :meth:`_unproject_c`: ``xy (..., 2)`` to rays ``(..., 3)``."""
        rx, ry, rz, valid = self._unproject_c(xy[..., 0], xy[..., 1])
        return np.stack([rx, ry, rz], axis=-1), valid

    def _parameters(self) -> dict[str, Any]:
        """Parameters as plain Python values, for files and reports."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]


def _finish(
    values: NDArray[np.float64], valid: BoolArray, dtype: np.dtype[Any]
) -> tuple[FloatArray, BoolArray]:
    """Invalidate non-finite results, store NaN where invalid, cast to ``dtype``."""
    valid = valid.copy()
    for k in range(values.shape[-1]):  # faster than isfinite(values).all(axis=-1)
        valid &= np.isfinite(values[..., k])
    out = values.astype(dtype, copy=False)
    if not valid.all():
        if out is values:
            out = out.copy()  # the kernels may return views of their inputs
        out[~valid] = np.nan
    return out, valid


def check_orientation(roll: Any, pitch: Any) -> tuple[float, float]:
    """Validate roll and pitch (radians)."""
    r = check_angle("roll", roll, -ROLL_LIMIT, ROLL_LIMIT)
    p = check_angle("pitch", pitch, -math.pi / 2, math.pi / 2)
    return r, p


def check_intrinsics(
    width: Any, height: Any, fx: Any, fy: Any, cx: Any, cy: Any
) -> tuple[int, int, float, float, float, float]:
    """Validate the size, focal lengths (pixels, > 0) and principal point (pixels)."""
    return (
        check_size("width", width),
        check_size("height", height),
        check_positive("fx", fx),
        check_positive("fy", fy),
        check_finite("cx", cx),
        check_finite("cy", cy),
    )


def set_fields(obj: object, **values: Any) -> None:
    """Store cleaned values on a frozen dataclass."""
    for name, value in values.items():
        object.__setattr__(obj, name, value)
