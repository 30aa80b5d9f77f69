"""A camera seen through a planar homography: what warps make of any camera model."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import NUMPY, is_array, is_numpy, namespace, requires_grad, to_numpy
from .._checks import as_float_array, check_homography, check_image_size
from ..errors import InvalidInputError, InvalidTypeError
from ._base import Array, BoolArray, Camera, FloatArray, override, replace_fields, set_fields
from ._batch import array_parameters, indexed
from ._projective import fill_projective

__all__ = ["Warped"]


@dataclasses.dataclass(frozen=True, eq=False)
class Warped(Camera):
    """The image of ``base`` mapped by a homography: ``project = H ∘ base.project``.

    Parameters
    ----------
    base : Camera
        Any camera model (including another ``Warped``), or a batch of cameras.
    homography : array_like, shape (3, 3) or (B, 3, 3)
        Maps base pixel coordinates (centres at ``+0.5``) to this camera's pixel
        coordinates, in homogeneous form. Its condition number in image units must be at
        most ``HOMOGRAPHY_CONDITION_LIMIT`` (1e8, [`pfields.limits`][pfields.limits]). It is
        stored normalised: scaled so that ``|H[2, 2]| = 1`` (or its largest entry is ±1
        when ``H[2, 2]`` is nearly 0) and signed so that the centre of the warped image
        comes from a point in front of the map, so ``H`` and ``c·H`` make the same camera
        for every ``c ≠ 0`` (to rounding); base points whose homogeneous coordinate is
        ``≤ 0`` (beyond the line at infinity) are invalid. A NumPy ``(3, 3)`` matrix (or a
        nested list) is one homography, shared by every camera of a batch ``base``; an
        array of another library, or of shape ``(B, 3, 3)``, is a parameter like any
        other (``docs/backends.md``): ``(B, 3, 3)`` makes a batch of ``B`` cameras, each
        homography checked and normalised on its own (the array keeps its graph).
    width, height : int
        Size of the warped image in pixels (as for every camera: each in
        ``[1, MAX_SIZE]``, ``width · height ≤ MAX_PIXELS``).

    Notes
    -----
    Roll and pitch are the base camera's; [`replace`][pfields.cameras.warped.Warped.replace] with
    ``roll`` or ``pitch``
    changes them on the base. ``pfields.stack`` of Warped cameras stacks their bases (one
    model and one base image size) and their homographies.
    """

    model = "warped"

    base: Camera
    homography: NDArray[np.float64]
    width: int
    height: int

    def __post_init__(self) -> None:
        if not isinstance(self.base, Camera):
            raise InvalidTypeError(f"base must be a pfields camera; got {type(self.base).__name__}")
        width, height = check_image_size(self.width, self.height)
        sizes = ((width, height), (self.base.width, self.base.height))
        value: Any = self.homography
        if not is_array(value) or (isinstance(value, np.ndarray) and value.ndim == 2):
            value = as_float_array("homography", value)
        if isinstance(value, np.ndarray) and value.ndim != 3:  # one matrix (or a bad shape)
            h = check_homography("homography", value, *sizes)
            h.setflags(write=False)
            inverse = np.linalg.inv(h)
            inverse.setflags(write=False)
            batch_shape = self.base.batch_shape
            set_fields(
                self,
                homography=h,
                width=width,
                height=height,
                _inverse=inverse,
                _homography_array=False,
                _batch_shape=batch_shape,
                _arrays=not self.base._plain,
            )
            return
        h, batch_shape = _checked_homographies(value, self.base, *sizes)
        set_fields(
            self,
            homography=h,
            width=width,
            height=height,
            _homography_array=True,
            _batch_shape=batch_shape,
            _arrays=True,
        )

    @property
    def roll(self) -> float:
        """Roll of the base camera, radians."""
        return self.base.roll

    @property
    def pitch(self) -> float:
        """Pitch of the base camera, radians."""
        return self.base.pitch

    @property
    def xp(self) -> Any:
        """The array-API namespace of the parameters (the base's and the homographies')."""
        values = list(self._array_values())
        return namespace(*values) if values else NUMPY

    def replace(self, **changes: Any) -> Camera:
        """Copy with changes; ``roll`` and ``pitch`` are applied to the base camera."""
        orientation = {k: changes.pop(k) for k in ("roll", "pitch") if k in changes}
        if orientation:
            base = changes.get("base", self.base)
            if not isinstance(base, Camera):
                raise InvalidTypeError(f"base must be a pfields camera; got {type(base).__name__}")
            changes["base"] = base.replace(**orientation)
        out: Camera = replace_fields(self, changes)
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Warped):
            return NotImplemented
        return (
            self.base == other.base
            and (self.width, self.height) == (other.width, other.height)
            and bool(np.array_equal(to_numpy(self.homography), to_numpy(other.homography)))
        )

    __hash__ = None  # type: ignore[assignment]

    # -- batches -----------------------------------------------------------------------------

    @override
    @classmethod
    def _item_ndim(cls, name: str) -> int:
        return 2 if name == "homography" else 0

    @override
    def _array_values(self) -> Iterator[Any]:
        yield from self.base._array_values()
        if self.__dict__.get("_homography_array", False):
            yield self.homography

    @override
    def _kernel_value(self, name: str, value: Any, xp: Any, dtype: Any, device: Any) -> Any:
        if name != "homography":
            return super()._kernel_value(name, value, xp, dtype, device)
        if is_array(value) and namespace(value) is xp:
            if value.dtype != dtype:
                value = xp.astype(value, dtype)  # keeps the graph
        else:
            host = to_numpy(value)  # copied for torch, which warns on read-only arrays
            value = (
                host.astype(dtype)
                if is_numpy(xp)
                else xp.asarray(np.array(host), dtype=dtype, device=device)
            )
        if value.ndim == 3:
            value = xp.reshape(value, (value.shape[0], 1, 3, 3))
        return value

    @override
    def _for_kernels(self, xp: Any, dtype: Any, device: Any) -> Any:
        out = super()._for_kernels(xp, dtype, device)
        if "_inverse" not in out.__dict__:
            object.__setattr__(out, "_inverse", _inverse(namespace(out.homography), out.homography))
        return out

    # -- transforms --------------------------------------------------------------------------

    @override
    def _warp(self, matrix: Array, width: int, height: int) -> Warped:
        # A homography of a Warped camera composes with its own (the same sums for a
        # batch and for each of its cameras, so that their items agree exactly).
        h = self.homography
        m = np.asarray(matrix, dtype=np.float64)
        if self.__dict__.get("_homography_array", False):
            xp = namespace(h)
            if is_numpy(xp):
                m = m.astype(h.dtype)
            else:
                m = xp.asarray(m, dtype=h.dtype, device=getattr(h, "device", "cpu"))
            return Warped(self.base, _product(xp, m, h), width, height)
        return Warped(self.base, _product(NUMPY, m, h), width, height)

    @override
    def _parameters(self) -> dict[str, Any]:
        return {
            "base": self.base,
            "homography": to_numpy(self.homography).tolist(),
            "width": self.width,
            "height": self.height,
        }

    # -- kernels -----------------------------------------------------------------------------

    @staticmethod
    def _apply(h: Array, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """Homogeneous image ``(u, v, w)`` of pixels ``(x, y)`` under ``h (..., 3, 3)``."""
        u = h[..., 0, 0] * x + h[..., 0, 1] * y + h[..., 0, 2]
        v = h[..., 1, 0] * x + h[..., 1, 1] * y + h[..., 1, 2]
        w = h[..., 2, 0] * x + h[..., 2, 1] * y + h[..., 2, 2]
        return u, v, w

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xp = namespace(sx, sy, sz)
        xb, yb, valid = self.base._project_c(sx, sy, sz)
        u, v, w = self._apply(self.homography, xb, yb)
        front = w > 0
        inv = 1.0 / xp.where(front, w, 1.0)
        return u * inv, v * inv, valid & front

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xb, yb, scale = self._base_pixel(x, y)
        rx, ry, rz, valid = self.base._unproject_c(xb, yb)
        return rx, ry, rz, valid & (scale > 0)

    def _base_pixel(self, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """The base pixel ``b`` under ``(x, y)``, and ``1/w`` for ``w`` the scale of ``H b̃``.

        ``1/w = H⁻¹[2]·(x, y, 1)`` is positive where ``b`` lies in front of the map;
        elsewhere it is returned as 0 and ``b`` is an arbitrary finite pixel (safe operands
        for the kernels).
        """
        xp = namespace(x, y)
        inverse: Array = self._inverse  # type: ignore[attr-defined]
        u, v, w_inv = self._apply(inverse, x, y)
        front = w_inv > 0
        inv = 1.0 / xp.where(front, w_inv, 1.0)
        return u * inv, v * inv, xp.where(front, w_inv, 0.0)

    @override
    def _project_near_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray]:
        xp = namespace(x, y, sx)
        xr, yr, _ = self._base_pixel(x, y)
        xb, yb, valid = self.base._project_near_c(xr, yr, sx, sy, sz)
        u, v, w = self._apply(self.homography, xb, yb)
        front = w > 0
        inv = 1.0 / xp.where(front, w, 1.0)
        return u * inv, v * inv, valid & front

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        # The Jacobian of the homography at the base pixel b = H⁻¹(x, y), applied to the
        # base derivative: J d = (H[:2, :2] d − (x, y) · (H[2, :2] · d)) / w with
        # w = H[2] · (b, 1). Evaluated at the pixel itself, not at a re-projection of s,
        # which for a periodic base (equirectangular) may be another representative.
        # 1/w comes from _base_pixel (0 beyond the line at infinity).
        h = self.homography
        xb, yb, inv = self._base_pixel(x, y)
        dx, dy = self.base._differential_c(xb, yb, sx, sy, sz, tx, ty, tz)
        dw = h[..., 2, 0] * dx + h[..., 2, 1] * dy
        return (
            (h[..., 0, 0] * dx + h[..., 0, 1] * dy - x * dw) * inv,
            (h[..., 1, 0] * dx + h[..., 1, 1] * dy - y * dw) * inv,
        )

    @override
    @property
    def _has_differential(self) -> bool:
        return self.base._has_differential

    @override
    def _ray_matrix(self) -> NDArray[np.float64] | None:
        # The base pixel of (x, y) is H⁻¹ p̃ (valid where its w > 0): a base whose every
        # pixel is valid with ray N_b (x, y, 1) — last row (0, 0, 1) — makes this camera
        # projective with N = N_b H⁻¹, whose last row is that of H⁻¹ exactly.
        if not self._plain:
            return None
        base = self.base._ray_matrix()
        if base is None or not np.array_equal(base[2], [0.0, 0.0, 1.0]):
            return None
        inverse: Array = self._inverse  # type: ignore[attr-defined]
        rays: NDArray[np.float64] = base @ inverse
        return rays

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """A homography of a projective base (a pinhole) is projective: its separable field.

        See ``pfields.cameras._projective``: the up vector points to the vertical vanishing
        point ``H K a`` (per-column and per-row terms), the latitude comes from the ray
        ``K⁻¹ H⁻¹ p̃``. Other bases, and homographies whose line at infinity comes near
        the image, take the generic route.
        """
        rays = self._ray_matrix()
        if rays is None:
            return None
        return fill_projective(rays, self.up_direction, up, latitude, valid)


def _checked_homographies(
    value: Any, base: Camera, size: tuple[int, int], base_size: tuple[int, int]
) -> tuple[Any, tuple[int, ...]]:
    """Homographies given as an array parameter, each checked and normalised on its own.

    Returns the stored array and the batch shape of the camera (with the base's). The
    array is ``value`` itself when every matrix is already normalised (graph and identity
    kept); else the normalised matrices (as each item's own check gives them), or, for an
    array that records gradients, ``value`` times per-matrix factors from the host (its
    graph kept; the factors are exact to rounding).
    """
    arrays = {"homography": value}
    arrays.update({f"base parameter {i}": v for i, v in enumerate(base._array_values())})
    _, host = array_parameters("warped", arrays, {"homography": 2})
    found = host["homography"]
    batch_shape = tuple(int(n) for n in found.shape[:-2])
    if base.batch_shape and batch_shape and base.batch_shape != batch_shape:
        raise InvalidInputError(
            f"homography holds {batch_shape[0]} matrices and base is a batch of "
            f"{base.batch_shape[0]} cameras; they must have one length"
        )
    shape = batch_shape or base.batch_shape
    matrices = found.reshape(-1, 3, 3)
    names = [indexed("homography", (i,) if batch_shape else ()) for i in range(len(matrices))]
    checked = np.stack(
        [check_homography(n, m, size, base_size) for n, m in zip(names, matrices, strict=True)]
    )
    if np.array_equal(checked, matrices):
        return value, shape
    xp = namespace(value)
    device = getattr(value, "device", "cpu")
    if is_numpy(xp):
        return checked.reshape(found.shape).astype(value.dtype), shape
    if not requires_grad(value):
        return xp.asarray(checked.reshape(found.shape), dtype=value.dtype, device=device), shape
    largest = np.abs(matrices).reshape(-1, 9).argmax(axis=1)
    rows = np.arange(len(matrices))
    factors = checked.reshape(-1, 9)[rows, largest] / matrices.reshape(-1, 9)[rows, largest]
    scale = xp.asarray(factors.reshape(*batch_shape, 1, 1), dtype=value.dtype, device=device)
    return value * scale, shape


def _inverse(xp: Any, h: Any) -> Any:
    """The inverses of homographies ``h (..., 3, 3)`` (adjugate over determinant).

    Written with elementwise operations so that it runs (and differentiates) on every
    namespace; the homographies are well conditioned (``check_homography``).
    """
    a, b, c = h[..., 0, 0], h[..., 0, 1], h[..., 0, 2]
    d, e, f = h[..., 1, 0], h[..., 1, 1], h[..., 1, 2]
    g, k, m = h[..., 2, 0], h[..., 2, 1], h[..., 2, 2]
    cof = (
        (e * m - f * k, c * k - b * m, b * f - c * e),
        (f * g - d * m, a * m - c * g, c * d - a * f),
        (d * k - e * g, b * g - a * k, a * e - b * d),
    )
    inv = 1.0 / (a * cof[0][0] + b * cof[1][0] + c * cof[2][0])
    rows = [xp.stack([x * inv for x in row], axis=-1) for row in cof]
    return xp.stack(rows, axis=-2)


def _product(xp: Any, m: Any, h: Any) -> Any:
    """``m @ h`` for 3 × 3 matrices (stacks broadcast), summed in one fixed order."""

    def entry(i: int, j: int) -> Any:
        return (
            m[..., i, 0] * h[..., 0, j] + m[..., i, 1] * h[..., 1, j] + m[..., i, 2] * h[..., 2, j]
        )

    rows = [xp.stack([entry(i, j) for j in range(3)], axis=-1) for i in range(3)]
    return xp.stack(rows, axis=-2)
