"""The Perspective Field type: up vectors, latitudes and validity, checked once.

A field holds arrays of one array library: NumPy (the tuned constructor below, read-only
arrays) or any other array-API library (torch, CuPy, JAX: the generic constructor of
``fields._generic``, which keeps the arrays in their library, dtype and device and the
autograd graph).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .._backend import dtype_name, fill_invalid, namespace, to_numpy
from .._checks import as_float_array, float_dtype
from ..errors import InvalidIndexError, InvalidInputError, InvalidTypeError
from ._generic import foreign, itemsize, namespace_float_dtype, validated_any

__all__ = ["PerspectiveField", "check_field", "namespace_float_dtype"]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]


class PerspectiveField:
    """Up vectors, latitudes and validity of a set of pixels (an image or any points).

    Parameters
    ----------
    up : array_like, shape (..., 2)
        Up vectors in pixel axes (x right, y down). Non-unit vectors are normalised; a
        zero-length vector at a valid pixel is an error. NumPy input (or lists); or an
        array of another array-API library (a torch tensor), see Notes.
    latitude : array_like, shape (...)
        Radians in ``[-π/2, π/2]``, positive above the horizon.
    valid : array_like of bool, shape (...), optional
        Defined pixels. Default: where both ``up`` and ``latitude`` are finite.
        Invalid pixels are stored as NaN.
    copy : bool, optional
        ``True`` (default): the field keeps copies; the caller's arrays are never touched.
        ``False``: float32/float64 ndarrays of one dtype that are writeable are validated
        in place and become the field's own (read-only; NaN written where invalid, non-unit
        vectors renormalised) — the cheap route for arrays the caller just made (file
        readers); other input is still copied.

    Raises
    ------
    InvalidInputError
        For mismatched shapes, non-finite values or zero up vectors where valid, or
        ``|latitude| > π/2``.
    InvalidTypeError
        For arrays that do not hold real numbers, or a ``valid`` that is not bool.

    Notes
    -----
    The arrays are read-only; up and latitude share one float dtype (float32 or
    float64; integers, bools and float16 become float64). The same type holds a full
    ``(H, W)`` field (``up (H, W, 2)``), a set of points (``up (N, 2)``), one point
    (``up (2,)``, ``latitude ()``) and batches (``up (B, H, W, 2)``).

    **Other array libraries.** When any argument is an array of another array-API library
    (torch, CuPy, JAX), the field keeps that library, device and dtype: ``up`` and
    ``latitude`` (and ``valid``, when given) must then be arrays of that one library on
    one device, up and latitude of one dtype, float32 or float64 (nothing is converted:
    an ``InvalidTypeError`` or ``InvalidInputError`` names the argument). The checks are
    those above; the values are computed with ``where`` and safe operands, without
    in-place writes, so the field is differentiable in ``up`` and ``latitude``: every
    valid up vector becomes ``up / ‖up‖`` (also when it is unit already, so that its
    gradient is that of the normalisation), latitudes within rounding of ``±π/2`` are
    clipped, and invalid pixels are NaN with a zero gradient. ``copy=False`` only spares
    the copy of ``valid``. Such arrays cannot be made read-only: do not write into them.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> f = pf.PerspectiveField(np.array([[0.0, -2.0]]), np.array([0.1]))
    >>> f.up.tolist(), f.valid.tolist()
    ([[0.0, -1.0]], [True])
    """

    __slots__ = ("_latitude", "_up", "_valid")

    # The constructor validates once, in a few vectorised passes: finite where valid, unit
    # up vectors (renormalised only where they are not unit to within rounding), latitudes
    # in range, NaN where invalid. ``copy=False`` lets it work on the caller's arrays.

    # NumPy arrays, or arrays of another array-API library (typed as such or Any).
    _up: FloatArray | Any
    _latitude: FloatArray | Any
    _valid: BoolArray | Any

    def __init__(
        self,
        up: ArrayLike,
        latitude: ArrayLike,
        valid: ArrayLike | None = None,
        *,
        copy: bool = True,
    ):
        if foreign(up) or foreign(latitude) or foreign(valid):
            if not isinstance(copy, bool):
                raise InvalidTypeError(f"copy must be a bool; got {type(copy).__name__}")
            self._set(*validated_any(up, latitude, valid, copy=copy))
            return
        u = as_float_array("up", up)
        lat = as_float_array("latitude", latitude)
        if u.ndim == 0 or u.shape[-1] != 2:
            hint = " — is this an RGB image?" if u.ndim >= 1 and u.shape[-1] in (3, 4) else ""
            raise InvalidInputError(f"up must have shape (..., H, W, 2); got {u.shape}{hint}")
        if u.shape[:-1] != lat.shape:
            raise InvalidInputError(
                f"latitude must have shape {u.shape[:-1]} to match up {u.shape}; got {lat.shape}"
            )
        if not isinstance(copy, bool):
            raise InvalidTypeError(f"copy must be a bool; got {type(copy).__name__}")
        mask = None if valid is None else _check_valid(valid, lat.shape)
        dtype = np.result_type(u.dtype, lat.dtype)
        # Our own arrays: the caller's are copied (unless handed over with copy=False).
        u = _own(u, dtype, copy and u is up)
        lat = _own(lat, dtype, copy and lat is latitude)
        self._set(*_validated(u, lat, mask, copy_mask=copy))

    @classmethod
    def unchecked(cls, up: FloatArray, latitude: FloatArray, valid: BoolArray) -> PerspectiveField:
        """Wrap arrays that already satisfy the invariants, without copying or checking.

        For pfields' kernels and trusted readers: ``up (..., 2)`` unit vectors and
        ``latitude (...)`` in ``[−π/2, π/2]`` of one float dtype, NaN exactly where the
        bool ``valid (...)`` is False, all three arrays of one library and device (NumPy
        or another array-API library). NumPy arrays are made read-only. Anything else
        breaks the field's guarantees; use the constructor for data you did not make.
        """
        field = cls.__new__(cls)
        field._set(up, latitude, valid)
        return field

    def _set(self, up: FloatArray, latitude: FloatArray, valid: BoolArray) -> None:
        for arr in (up, latitude, valid):
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
        object.__setattr__(self, "_up", up)
        object.__setattr__(self, "_latitude", latitude)
        object.__setattr__(self, "_valid", valid)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("PerspectiveField is immutable")

    def __reduce__(self) -> tuple[Any, tuple[Any, Any, Any]]:
        """Pickle (and ``copy``) as the three arrays: a field crosses processes whole."""
        return PerspectiveField.unchecked, (self._up, self._latitude, self._valid)

    @property
    def up(self) -> FloatArray:
        """Unit up vectors, shape (..., 2), pixel axes; NaN where invalid."""
        return self._up

    @property
    def latitude(self) -> FloatArray:
        """Latitudes in radians, shape (...); NaN where invalid."""
        return self._latitude

    @property
    def valid(self) -> BoolArray:
        """Where the field is defined, bool, shape (...)."""
        return self._valid

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the pixel grid or point set (the latitude's shape)."""
        return tuple(self._latitude.shape)

    @property
    def dtype(self) -> Any:
        """The float dtype of ``up`` and ``latitude`` (of the arrays' library)."""
        return self._latitude.dtype

    @property
    def xp(self) -> Any:
        """The array-API namespace of the arrays (``array_api_compat.numpy`` for NumPy)."""
        return namespace(self._up)

    @property
    def device(self) -> Any:
        """The device of the arrays (``"cpu"`` for NumPy)."""
        if isinstance(self._up, np.ndarray):
            return "cpu"
        return getattr(self._up, "device", "cpu")

    def to_numpy(self) -> PerspectiveField:
        """The field as NumPy arrays on the host: copies, cut from any autograd graph.

        A NumPy field is returned as it is (its arrays are read-only already).
        """
        if isinstance(self._up, np.ndarray):
            return self
        return PerspectiveField.unchecked(
            *(np.array(to_numpy(a)) for a in (self._up, self._latitude, self._valid))
        )

    @property
    def height(self) -> int:
        """Number of rows of a field over an image (``shape[-2]``)."""
        if self._latitude.ndim < 2:
            raise InvalidInputError(f"a field of shape {self.shape} has no height")
        return int(self._latitude.shape[-2])

    @property
    def width(self) -> int:
        """Number of columns of a field over an image (``shape[-1]``)."""
        if self._latitude.ndim < 2:
            raise InvalidInputError(f"a field of shape {self.shape} has no width")
        return int(self._latitude.shape[-1])

    def astype(self, dtype: DTypeLike) -> PerspectiveField:
        """The same field with up and latitude in another float dtype (float32 or float64).

        Up vectors are renormalised when the precision grows, so that they stay unit to
        the new dtype's rounding. ``dtype`` is a NumPy dtype, a name (``"float32"``) or,
        for a field of another library, that library's dtype (``torch.float32``); the
        field stays in its library and on its device (differentiably).
        """
        if not isinstance(self._up, np.ndarray):
            return self._astype_any(dtype)
        dt = float_dtype(dtype)
        up = self._up.astype(dt)
        if dt.itemsize > self._up.dtype.itemsize:
            with np.errstate(invalid="ignore"):
                up /= np.hypot(up[..., 0], up[..., 1])[..., None]
        return PerspectiveField.unchecked(up, self._latitude.astype(dt), self._valid)

    def _astype_any(self, dtype: Any) -> PerspectiveField:
        """``astype`` of a field of another library (``where`` with safe operands)."""
        xp = self.xp
        dt = namespace_float_dtype(xp, dtype)
        up = xp.astype(self._up, dt)
        if itemsize(xp, dt) > itemsize(xp, self.dtype):
            inside = self._valid[..., None]
            safe = xp.where(inside, up, 1.0)
            norm = xp.sqrt(xp.sum(safe * safe, axis=-1, keepdims=True))
            up = xp.where(inside, safe / norm, xp.nan)
        return PerspectiveField.unchecked(up, xp.astype(self._latitude, dt), self._valid)

    def __getitem__(self, index: Any) -> PerspectiveField:
        """Index the pixel dimensions, e.g. ``field[10:50, 20:80]`` or ``field[..., ::2]``.

        Any NumPy index of the latitude's shape (ints, slices, ``...``, ``None``, integer
        and bool arrays) selects the same pixels of up, latitude and valid; basic indices
        give views. An int index of a single pixel gives a 0-d field; ``field[i]`` of a
        batch ``(B, H, W)`` is its ``i``-th field. A field of another library is indexed
        by that library's rules (torch: no negative steps; its own bool and integer
        tensors) and stays in it.

        Raises
        ------
        InvalidIndexError
            For an index out of range, or that is not an index (also an ``IndexError``).
        """
        key = index if isinstance(index, tuple) else (index,)
        up_key = (*key, slice(None))  # the same pixels, both components
        plain = isinstance(self._up, np.ndarray)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # e.g. NumPy's deprecated index forms
                lat = self._latitude[key]
                up = self._up[up_key]
                valid = self._valid[key]
                if plain:
                    lat, up, valid = np.asarray(lat), np.asarray(up), np.asarray(valid)
        except (IndexError, TypeError, ValueError, OverflowError, RuntimeError, Warning) as error:
            raise InvalidIndexError(
                f"cannot index a field of shape {self.shape} with {index!r}: {error}"
            ) from error
        if tuple(up.shape) != (*lat.shape, 2) or tuple(valid.shape) != tuple(lat.shape):
            raise InvalidIndexError(
                f"index {index!r} does not select whole up vectors of a field of shape "
                f"{self.shape}; index the pixel dimensions only"
            )
        return PerspectiveField.unchecked(up, lat, valid)

    def __repr__(self) -> str:
        if isinstance(self._up, np.ndarray):
            return (
                f"PerspectiveField(shape={self.shape}, dtype={self.dtype}, "
                f"valid={int(self._valid.sum())}/{self._valid.size})"
            )
        xp = self.xp
        library = type(self._up).__module__.split(".")[0]
        return (
            f"PerspectiveField(shape={self.shape}, dtype={dtype_name(xp, self.dtype)}, "
            f"valid={int(xp.sum(xp.astype(self._valid, xp.int64)))}/{math.prod(self.shape)}, "
            f"library={library}, device={self.device})"
        )


def _check_valid(valid: ArrayLike, shape: tuple[int, ...]) -> BoolArray:
    try:
        mask = np.asarray(valid)
    except Exception as error:
        raise InvalidTypeError(f"valid must be a bool array; got {type(valid).__name__}") from error
    if mask.dtype != np.bool_:
        raise InvalidTypeError(f"valid must be a bool array; got dtype {mask.dtype}")
    if mask.shape != shape:
        raise InvalidInputError(f"valid must have shape {shape}; got {mask.shape}")
    return mask


def _own(array: FloatArray, dtype: np.dtype[Any], copy: bool) -> FloatArray:
    """``array`` as a writeable, owned array of ``dtype`` (a copy unless allowed and fit)."""
    if copy or array.dtype != dtype or not array.flags.writeable:
        out: FloatArray = np.array(array, dtype=dtype)
        return out
    return array


def _validated(
    u: FloatArray, lat: FloatArray, mask: BoolArray | None, *, copy_mask: bool
) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Check and normalise a field's arrays in place (``u``, ``lat`` are ours to write).

    One test finds the pixels that need nothing: a unit up vector (to rounding) and a
    latitude in range, both False for NaN and infinities. Only the others (invalid pixels,
    and the rare valid ones to renormalise, clip or refuse) are looked at further.
    """
    if lat.ndim == 0:  # one point: the same checks on views of shape (1,)
        one = None if mask is None else mask.reshape(1)
        valid = _validated(u.reshape(1, 2), lat.reshape(1), one, copy_mask=copy_mask)[2]
        return u, lat, valid.reshape(())
    tolerance = 16 * np.finfo(lat.dtype).eps
    with np.errstate(all="ignore"):
        square = np.square(u)
        deviation = np.add(square[..., 0], square[..., 1])
        del square
        deviation -= 1
        np.abs(deviation, out=deviation)
        good = deviation <= tolerance
        good &= np.abs(lat) <= math.pi / 2
        if mask is None:
            if good.all():
                return u, lat, np.ones(lat.shape, dtype=bool)
            mask = np.isfinite(lat)
            mask &= np.isfinite(u[..., 0])
            mask &= np.isfinite(u[..., 1])
        elif copy_mask or not mask.flags.writeable:
            mask = mask.copy()
        suspect = ~good
        suspect &= mask
        if suspect.any():
            _repair(u, lat, np.nonzero(suspect))
    fill_invalid(u, lat, mask)
    return u, lat, mask


def _repair(u: FloatArray, lat: FloatArray, where: tuple[NDArray[np.intp], ...]) -> None:
    """Valid pixels ``where`` that are not plainly fine: refuse, clip or renormalise them."""
    v = u[where].astype(np.float64)
    phi = lat[where].astype(np.float64)
    finite = np.isfinite(phi) & np.isfinite(v).all(axis=-1)

    def first(bad: NDArray[np.bool_]) -> tuple[int, ...]:
        k = int(np.argmax(bad))
        return tuple(int(axis[k]) for axis in where)

    if not finite.all():
        raise InvalidInputError(
            f"up and latitude must be finite where valid is True; {int((~finite).sum())} "
            f"pixel(s) are not, the first at index {first(~finite)}"
        )
    if (np.abs(phi) > math.pi / 2 * (1 + 1e-7)).any():
        worst = float(np.max(np.abs(phi)))
        raise InvalidInputError(
            f"latitude must lie in [-π/2, π/2] radians; got |latitude| up to {worst:g}"
            " — is it in degrees? Use np.radians"
        )
    lat[where] = np.clip(phi, -math.pi / 2, math.pi / 2)
    largest = np.maximum(np.abs(v[:, 0]), np.abs(v[:, 1]))
    if (largest == 0).any():
        raise InvalidInputError(
            f"up vectors must be non-zero where valid; {int((largest == 0).sum())} are zero, "
            f"the first at index {first(largest == 0)}"
        )
    _, exponent = np.frexp(largest)
    v = np.ldexp(v, -exponent[:, None])  # exact: powers of two
    v /= np.hypot(v[:, 0], v[:, 1])[:, None]
    u[where] = v


def check_field(value: object, name: str = "field", *, image: bool = False) -> PerspectiveField:
    """``value`` if it is a PerspectiveField (over an image ``(H, W)`` if ``image``).

    ``image=True`` is for the operations that work on NumPy image fields only (pictures,
    calibration, the horizon, the applications): a field of another array library is
    refused there with an error that names ``to_numpy()``.
    """
    if not isinstance(image, bool):
        raise InvalidTypeError(f"image must be a bool; got {type(image).__name__}")
    if not isinstance(value, PerspectiveField):
        raise InvalidTypeError(
            f"{name} must be a PerspectiveField; got {type(value).__name__}"
            " — build one with pfields.PerspectiveField(up, latitude)"
        )
    if image and not isinstance(value.up, np.ndarray):
        raise InvalidTypeError(
            f"{name} must hold NumPy arrays here; got a field of "
            f"{type(value.up).__module__.split('.')[0]} arrays — pass field.to_numpy()"
        )
    if image and len(value.shape) != 2:
        raise InvalidInputError(
            f"{name} must be an image field with up (H, W, 2); got up of shape {value.up.shape}"
        )
    return value
