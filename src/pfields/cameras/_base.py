"""The camera interface shared by every model, and the model protocol.

A camera model is one class derived from [`Camera`][pfields.cameras._base.Camera] (most from
[`IntrinsicCamera`][pfields.cameras.IntrinsicCamera]) plus one registry line
([`register_model`][pfields.cameras.register_model]). Its rules live on the class:

- **kernels** (float64 components in, no validation): ``_project_c`` and ``_unproject_c``
  (required), ``_differential_c`` (optional: the analytic derivative of the projection;
  without it fields come from finite differences) and ``_project_near_c`` (models with a
  periodic coordinate);
- **transform hooks**: what a crop (``_crop``), a resize (``_resize``), a flip
  (``_hflip``, ``_vflip``), a quarter turn (``_rot90``) and an in-plane rotation
  (``_rotate``) make of the camera — a camera of the same model, or ``None`` when the result
  is only a [`Warped`][pfields.cameras.Warped] camera, which ``_warp`` then builds;
- **fast paths** a model may override: ``_fill_grid`` (a whole field at once, e.g. a
  separable closed form; it may leave ill-conditioned pixels to the generic kernel),
  ``_world_directions`` (the rays of rows of pixels, for rendering), ``_horizon_line``
  (the horizon when the model images it as a straight line) and ``_ray_matrix`` (the
  matrix of a projective model, which ``Warped`` composes);
- **files**: ``_parameters`` and ``_from_parameters`` (what
  [`dict_from_camera`][pfields.cameras.dict_from_camera] writes and reads).

These underscore methods are the *model protocol*: pfields' own layers call them (the
architecture test lists them), users call the public methods.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._backend import NUMPY, is_array, is_numpy, namespace, to_numpy
from .._checks import inside_coordinate_limit, points
from ..errors import InvalidIndexError, InvalidInputError, InvalidTypeError
from ._points import kernel_input, project_any, unproject_any
from .rotation import up_direction

if TYPE_CHECKING:
    from ._intrinsic import Parameter

__all__ = ["MODEL_PROTOCOL", "Camera", "check_camera"]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]
Array = NDArray[np.float64]

if TYPE_CHECKING:
    from typing_extensions import override as override
else:

    def override(method: Any) -> Any:
        """``typing.override`` for the type checker (a misspelt hook is an error); a no-op."""
        return method


#: The underscore methods of [`Camera`][pfields.cameras._base.Camera] that other layers of pfields
#: may call.
MODEL_PROTOCOL = frozenset(
    {
        "_project_c",
        "_unproject_c",
        "_for_kernels",
        "_kernel_input",
        "_up_axes",
        "_plain",
        "_numpy_route",
        "_differential_c",
        "_project_near_c",
        "_has_differential",
        "_project",
        "_unproject",
        "_crop",
        "_resize",
        "_hflip",
        "_vflip",
        "_rot90",
        "_rotate",
        "_warp",
        "_fill_grid",
        "_focal_for_vfov",
        "_unit",
        "_unit_radius",
        "_world_directions",
        "_pinhole_pixels",
        "_horizon_line",
        "_ray_matrix",
        "_parameters",
        "_from_parameters",
        # the distortion family (optional; calibration's implicit Jacobian and warm start)
        "_distortion",
        "_terms",
        "_distort",
        "_to_plane",
        "_to_plane_and_angle",
        "_from_plane",
        "_plane_differential",
    }
)


class Camera(abc.ABC):
    """Intrinsics plus orientation to gravity (roll, pitch) of one image.

    Every model is an immutable dataclass in pixel units with the conventions of
    [`pfields.conventions`][pfields.conventions]. See the module docstring for the protocol a model
    implements.
    """

    #: Model name used in files, in ``pfields.cameras.MODELS`` and on the command line.
    model: ClassVar[str]
    #: The model's own parameters (validated on construction; read by calibration and the
    #: samplers); see [`IntrinsicCamera`][pfields.cameras.IntrinsicCamera].
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    #: ``m(−mx, my)`` mirrors ``m``: left–right and top–bottom flips keep the model.
    mirror_symmetric: ClassVar[bool] = False
    #: ``m`` commutes with a quarter turn of ``(mx, my)``: ``Rot90`` keeps the model.
    quarter_turn_symmetric: ClassVar[bool] = False
    #: Parameters a field does not determine (calibration holds them fixed).
    gauge_parameters: ClassVar[frozenset[str]] = frozenset()
    #: Models that are this one with its own parameters at their defaults (a calibration of
    #: this model may start from a camera of theirs).
    special_cases: ClassVar[tuple[str, ...]] = ()

    width: int
    height: int

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # The dataclass decorator (which runs after this) adds its field-tuple ``__eq__``
        # only where the class has none: give every model the array-aware one, so that
        # batches (fields holding arrays) compare as cameras, not as arrays.
        if "__eq__" not in cls.__dict__:
            cls.__eq__ = Camera._same_as  # type: ignore[method-assign,assignment]

    def _same_as(self, other: object) -> Any:
        """Equality of two cameras of one model (a bool; ``NotImplemented`` for others).

        Every field equal, arrays element-wise.

        A batch equals a camera of the same model whose parameters hold the same values
        in the same shapes (in any array library: compared on the host); a batch never
        equals a plain camera.
        """
        if other.__class__ is not self.__class__:
            return NotImplemented
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if not f.compare:
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if is_array(a) or is_array(b):
                left = to_numpy(a) if is_array(a) else np.asarray(a)
                right = to_numpy(b) if is_array(b) else np.asarray(b)
                if left.shape != right.shape or not np.array_equal(left, right):
                    return False
            elif a != b:
                return False
        return True

    @property
    @abc.abstractmethod
    def roll(self) -> float:
        """Roll in radians; ``> 0`` tilts the up vectors to the image left."""

    @property
    @abc.abstractmethod
    def pitch(self) -> float:
        """Pitch in radians; ``> 0`` looks up."""

    @property
    def up_direction(self) -> Any:
        """World up in the camera frame, shape ``batch_shape + (3,)``.

        ``(-sin r cos p, -cos r cos p, sin p)``: a NumPy array for a plain camera, an
        array of the parameters' namespace for a batch.
        """
        if self._plain:
            return up_direction(self.roll, self.pitch)
        cam = self._for_kernels(self.xp, self.dtype, self.device)
        xp = self.xp
        shape = (*self.batch_shape, 1) if self.batch_shape else ()
        axes = [
            xp.broadcast_to(c if is_array(c) else xp.asarray(c, dtype=self.dtype), shape)
            for c in cam._up_axes()
        ]
        return xp.reshape(xp.stack(axes, axis=-1), (*self.batch_shape, 3))

    # -- batches -----------------------------------------------------------------------------

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """``()`` for one camera, ``(B,)`` for a batch of ``B`` (parameters of shape ``(B,)``)."""
        shape: tuple[int, ...] = self.__dict__.get("_batch_shape", ())
        return shape

    @property
    def xp(self) -> Any:
        """The array-API namespace of the parameters (NumPy's when they are numbers)."""
        if not self.__dict__.get("_arrays", False):
            return NUMPY
        return namespace(*(getattr(self, n) for n in self._batch_fields()))

    @property
    def dtype(self) -> Any:
        """The float dtype of the array parameters (``xp.float64`` when they are numbers)."""
        for value in self._array_values():
            return value.dtype
        return self.xp.float64

    @property
    def device(self) -> Any:
        """The device of the array parameters (``"cpu"`` when they are numbers)."""
        for value in self._array_values():
            return getattr(value, "device", "cpu")
        return "cpu"

    @property
    def _plain(self) -> bool:
        """One camera whose parameters are all numbers (the NumPy scalar path)."""
        return not self.__dict__.get("_arrays", False)

    def __len__(self) -> int:
        if not self.batch_shape:
            raise InvalidTypeError(
                f"a single {self.model} camera has no len(); only a batch "
                "(pfields.stack, or parameters of shape (B,)) has one"
            )
        return self.batch_shape[0]

    def __bool__(self) -> bool:
        return True

    def __getitem__(self, index: Any) -> Camera:
        """The ``index``-th camera of a batch, as a plain camera (its parameters numbers)."""
        if not self.batch_shape:
            raise InvalidIndexError(f"a single {self.model} camera cannot be indexed")
        if isinstance(index, bool) or not isinstance(index, int | np.integer):
            raise InvalidIndexError(
                f"a camera batch is indexed by an int; got {type(index).__name__}"
            )
        n = self.batch_shape[0]
        i = int(index)
        if not -n <= i < n:
            raise InvalidIndexError(f"index {i} is out of range for a batch of {n} cameras")
        return self._item(i % n, self._host())

    def __iter__(self) -> Iterator[Camera]:
        if not self.batch_shape:
            raise InvalidTypeError(f"a single {self.model} camera is not iterable")
        host = self._host()
        return (self._item(i, host) for i in range(self.batch_shape[0]))

    @classmethod
    def _batch_fields(cls) -> tuple[str, ...]:
        """The dataclass fields that may hold arrays (every one but ``width``, ``height``)."""
        return _batch_fields_of(cls)

    def _array_values(self) -> Iterator[Any]:
        for name in self._batch_fields():
            value = getattr(self, name)
            if isinstance(value, Camera):
                yield from value._array_values()
            elif is_array(value):
                yield value

    def _host(self) -> dict[str, Any]:
        """The batch fields with arrays copied to host NumPy (cameras as they are)."""
        out: dict[str, Any] = {}
        for name in self._batch_fields():
            value = getattr(self, name)
            out[name] = to_numpy(value) if is_array(value) else value
        return out

    def _item(self, i: int, host: dict[str, Any]) -> Camera:
        """Camera ``i`` of the batch from the host copies ``host`` of the batch fields."""
        values: dict[str, Any] = {}
        for name, value in host.items():
            if isinstance(value, Camera):
                values[name] = value[i] if value.batch_shape else value
            elif isinstance(value, np.ndarray) and value.ndim > self._item_ndim(name):
                values[name] = _number(value[i])
            elif isinstance(value, np.ndarray):
                values[name] = _number(value)
            else:
                values[name] = value
        return self.replace(**values)

    @classmethod
    def _item_ndim(cls, name: str) -> int:
        """Dimensions of one camera's value of a batch field (2 for a homography)."""
        return 0

    def _for_kernels(self, xp: Any, dtype: Any, device: Any) -> Any:
        """The camera as the kernels take it: every parameter an array of ``xp``.

        For a batch, arrays of shape ``(B, 1)`` (item dimensions after), broadcasting
        against points of shape ``(B or 1, N)``; for one camera, 0-d arrays. Numbers
        become arrays of ``dtype`` on ``device``, except on NumPy, where they stay numbers
        (the NumPy scalar path). Not validated again; cached per namespace, dtype and device.
        """
        if self._plain and is_numpy(xp):
            return self
        key = (xp.__name__, str(dtype), str(device))
        cache: dict[tuple[str, str, str], Any] = self.__dict__.setdefault("_kernel_cameras", {})
        if key not in cache:
            new = object.__new__(type(self))
            for f in dataclasses.fields(self):  # type: ignore[arg-type]
                value = getattr(self, f.name)
                if f.name in self._batch_fields():
                    value = self._kernel_value(f.name, value, xp, dtype, device)
                object.__setattr__(new, f.name, value)
            object.__setattr__(new, "_batch_shape", self.batch_shape)
            object.__setattr__(new, "_arrays", True)
            object.__setattr__(new, "_kernel_cameras", {key: new})
            cache[key] = new
        return cache[key]

    def _kernel_value(self, name: str, value: Any, xp: Any, dtype: Any, device: Any) -> Any:
        if isinstance(value, Camera):
            return value._for_kernels(xp, dtype, device)
        if not is_array(value):
            if is_numpy(xp):
                return value
            return xp.asarray(value, dtype=dtype, device=device)
        if namespace(value) is not xp:
            value = xp.asarray(to_numpy(value), dtype=dtype, device=device)
        if self.batch_shape:
            item = tuple(value.shape[1:])
            value = xp.reshape(value, (self.batch_shape[0], 1, *item))
        return value

    def _kernel_input(self, value: object, dim: int, name: str) -> Any:
        """Points ``value (..., dim)`` as the kernels take them (``cameras._points``)."""
        return kernel_input(self, value, dim, name)

    def _up_axes(self) -> tuple[Any, Any, Any]:
        """World up ``(ax, ay, az)`` in the camera frame, as the kernels' parameters broadcast."""
        if self._plain:
            ax, ay, az = (float(v) for v in self.up_direction)
            return ax, ay, az
        xp = namespace(self.roll, self.pitch)
        cp = xp.cos(self.pitch)
        return -xp.sin(self.roll) * cp, -xp.cos(self.roll) * cp, xp.sin(self.pitch)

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
            Where the model can project the point (non-finite points never).
        """
        if not self._numpy_route(points_3d):
            return project_any(self, points_3d)
        s = points("points_3d", points_3d, 3)
        with np.errstate(all="ignore"):
            xy, valid = self._project(_exactly_scaled(s.astype(np.float64, copy=False)))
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
            before the unified model's fold, ...); never where a coordinate is not finite
            or beyond ``COORDINATE_LIMIT`` (``1e12`` pixels, [`pfields.limits`][pfields.limits]).
        """
        if not self._numpy_route(xy):
            return unproject_any(self, xy)
        p = points("xy", xy, 2)
        p64 = p.astype(np.float64, copy=False)
        with np.errstate(all="ignore"):
            rays, valid = self._unproject(p64)
            valid &= inside_coordinate_limit(p64)
            # Unit to rounding whatever the kernel's conditioning (a model's ray components
            # can each be accurate and their norm off by 1e-8, e.g. the FOV model at
            # ω → 0 with pixels 1e5 focal lengths out); a zero norm becomes invalid.
            rays = rays / np.sqrt(np.einsum("...i,...i->...", rays, rays))[..., None]
        return _finish(rays, valid, p.dtype)

    def _numpy_route(self, value: object) -> bool:
        """Whether a call with ``value`` takes the NumPy scalar path (else the generic one)."""
        return self._plain and (isinstance(value, np.ndarray) or not is_array(value))

    def replace(self, **changes: Any) -> Camera:
        """Return a copy with some parameters changed (validated again)."""
        out: Camera = replace_fields(self, changes)
        return out

    # -- kernels: float64 components in, no validation ----------------------------------

    @abc.abstractmethod
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        """Project points ``(sx, sy, sz)`` (any length); return x, y and valid."""

    @abc.abstractmethod
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        """Rays ``(rx, ry, rz)`` through pixels ``(x, y)``, and valid.

        Unit to the kernel's conditioning (not always to rounding: 6e-8 off for the FOV
        model as ``ω → 0`` far out); the callers that need unit rays normalise them once
        (``unproject``, ``unproject_any``, ``fields.field_kernel``).
        """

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

        Equal to ``_project_c`` except for models with a periodic coordinate
        (equirectangular longitude), whose projection is defined up to a period.
        """
        return self._project_c(sx, sy, sz)

    @property
    def _has_differential(self) -> bool:
        return type(self)._differential_c is not Camera._differential_c

    def _project(self, s: Array) -> tuple[Array, BoolArray]:
        """Array form of ``_project_c``: ``s (..., 3)`` to ``xy (..., 2)``."""
        x, y, valid = self._project_c(s[..., 0], s[..., 1], s[..., 2])
        return np.stack([x, y], axis=-1), valid

    def _unproject(self, xy: Array) -> tuple[Array, BoolArray]:
        """Array form of ``_unproject_c``: ``xy (..., 2)`` to rays ``(..., 3)``."""
        rx, ry, rz, valid = self._unproject_c(xy[..., 0], xy[..., 1])
        return np.stack([rx, ry, rz], axis=-1), valid

    # -- transform hooks: the same model, or None (the transform then warps) ------------

    def _crop(self, x0: int, y0: int, width: int, height: int) -> Camera | None:
        """The camera of the box ``[x0, x0 + width) × [y0, y0 + height)``, or None."""
        return None

    def _resize(self, width: int, height: int) -> Camera | None:
        """The camera of the image scaled to ``width × height``, or None."""
        return None

    def _hflip(self) -> Camera | None:
        """The camera of the image mirrored left–right, or None."""
        return None

    def _vflip(self) -> Camera | None:
        """The camera of the image mirrored top–bottom, or None."""
        return None

    def _rot90(self) -> Camera | None:
        """The camera of the image turned a quarter turn counter-clockwise, or None."""
        return None

    def _rotate(self, angle: float, matrix: Array) -> Camera | None:
        """The camera of the image content rotated by ``angle`` (pixel map ``matrix``), or None."""
        return None

    def _warp(self, matrix: Array, width: int, height: int) -> Camera:
        """The camera seen through the homography ``matrix`` (a ``Warped`` camera)."""
        from .warped import Warped

        return Warped(self, matrix, width, height)

    # -- fast paths a model may override -----------------------------------------------------

    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """Write the closed-form field of every pixel into the outputs; None if no fast path.

        ``up (H, W, 2)``, ``latitude (H, W)`` and ``valid (H, W)`` are preallocated in the
        requested dtype; invalid pixels get NaN. Return the flat indices (into ``H·W``) of
        the pixels the fast path cannot compute to its stated accuracy in this dtype (next
        to the zenith, at a rim; ``NO_PIXELS`` when it wrote every pixel): the caller
        recomputes those with the generic float64 kernel. None (nothing written): the
        generic kernel computes every pixel.
        """
        return None

    def _ray_matrix(self) -> NDArray[np.float64] | None:
        """``N`` (3, 3) if the model is projective: the ray of pixel ``(x, y)`` is ``N p̃``.

        ``p̃ = (x, y, 1)``. The pixel is valid exactly where ``(N p̃)_z > 0`` (evaluated as
        ``N[2, 0]·x + N[2, 1]·y + N[2, 2]``), and its unit ray is then ``N p̃ / |N p̃|``.
        None for other models (the default). A pinhole's is ``K⁻¹``; a homography of it
        composes (``Warped``'s grid fast path reads its base's).
        """
        return None

    def _world_directions(
        self, rotation: Array, i0: int, i1: int
    ) -> tuple[Array, Array, Array, BoolArray | None]:
        """World directions ``Rᵀ r`` (any length) of the pixel centres of rows ``i0:i1``.

        Returns the three components, shape ``(i1 − i0, W)``, and the validity (None when
        every pixel is valid). Models whose rays are separable override this.
        """
        shape = (i1 - i0, self.width)
        x = np.broadcast_to(np.arange(self.width) + 0.5, shape)
        y = np.broadcast_to((np.arange(i0, i1) + 0.5)[:, None], shape)
        with np.errstate(all="ignore"):
            rx, ry, rz, valid = self._unproject_c(x, y)
        valid = valid & np.isfinite(rx) & np.isfinite(ry) & np.isfinite(rz)
        if not valid.all():
            invalid = ~valid
            rx, ry, rz = (np.where(invalid, 0.0, c) for c in (rx, ry, rz))
        d = tuple(rotation[0, k] * rx + rotation[1, k] * ry + rotation[2, k] * rz for k in range(3))
        return d[0], d[1], d[2], valid

    def _pinhole_pixels(
        self, target: Camera, i0: int, i1: int, px: FloatArray, py: FloatArray
    ) -> BoolArray | None:
        """The pixels of the rays of rows ``i0:i1`` of ``target`` in this camera.

        A fast path of the undistortion maps (``reproject_maps`` to a pinhole of this
        camera's roll and pitch): the pixels, in OpenCV's convention (centres at integers,
        pfields' pixel − 0.5), written into the float32 ``px, py`` of shape
        ``(i1 − i0, target.width)``; returns where ``_project_c`` accepts the ray and the
        pixel lies in ``[0, W] × [0, H]`` of this camera. None (the default, and for other
        targets): no such path, nothing written.
        """
        return None

    def _horizon_line(self) -> NDArray[np.float64] | None:
        """The horizon as a homogeneous image line ``l`` (``l·(x, y, 1) = 0``), or None.

        Only for models that image the horizon plane as a straight line.
        """
        return None

    # -- files -------------------------------------------------------------------------------

    def _parameters(self) -> dict[str, Any]:
        """Parameters as plain Python values, for files and reports."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    @classmethod
    def _from_parameters(cls, parameters: dict[str, Any]) -> Camera:
        """The camera of ``_parameters``' output (nested cameras already decoded)."""
        return cls(**parameters)


@functools.cache
def _batch_fields_of(cls: type) -> tuple[str, ...]:
    """``Camera._batch_fields`` of a model, kept per class (it is read on every construction)."""
    return tuple(f.name for f in dataclasses.fields(cls) if f.name not in ("width", "height"))


def _number(value: Any) -> Any:
    """A 0-d host value as a Python float (other values unchanged)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return float(value)
    return value


def check_camera(value: object, name: str = "camera") -> Camera:
    """``value`` if it is a pfields camera, else an error naming ``name``."""
    if not isinstance(value, Camera):
        raise InvalidTypeError(f"{name} must be a pfields camera; got {type(value).__name__}")
    return value


def replace_fields(camera: Any, changes: dict[str, Any]) -> Any:
    """``dataclasses.replace`` with unknown names refused as an ``InvalidInputError``."""
    names = {f.name for f in dataclasses.fields(camera) if f.init}
    unknown = sorted(str(k) for k in changes if k not in names)
    if unknown:
        raise InvalidInputError(
            f"a {camera.model} camera has no parameter {', '.join(unknown)}; "
            f"its parameters are {sorted(names)}"
        )
    return dataclasses.replace(camera, **changes)


def _exactly_scaled(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Directions ``s (..., 3)`` scaled by powers of two (exactly) into a safe range.

    Only their direction matters; components beyond ``1e±150`` would overflow or lose
    precision in the kernels' squares. Others are returned unchanged.
    """
    largest = np.max(np.abs(s), axis=-1) if s.size else np.zeros(s.shape[:-1])
    with np.errstate(invalid="ignore"):
        safe = (largest >= 1e-150) & (largest <= 1e150)
    if bool(safe.all()):
        return s
    _, exponent = np.frexp(np.where(np.isfinite(largest), largest, 1.0))
    out: NDArray[np.float64] = np.ldexp(s, -exponent[..., None])
    return out


def _finish(
    values: NDArray[np.float64], valid: BoolArray, dtype: np.dtype[Any]
) -> tuple[FloatArray, BoolArray]:
    """Invalidate non-finite results, store NaN where invalid, cast to ``dtype``."""
    valid = valid.copy()
    for k in range(values.shape[-1]):  # faster than isfinite(values).all(axis=-1)
        valid &= np.isfinite(values[..., k])
    with np.errstate(over="ignore"):
        out = values.astype(dtype, copy=False)
    if out is not values:  # float32: values beyond its range are not representable there
        for k in range(out.shape[-1]):
            valid &= np.isfinite(out[..., k])
    if not valid.all():
        if out is values:
            out = out.copy()  # the kernels may return views of their inputs
        out[~valid] = np.nan
    return out, valid


def set_fields(obj: object, **values: Any) -> None:
    """Store cleaned values on a frozen dataclass."""
    for name, value in values.items():
        object.__setattr__(obj, name, value)
