"""Batches of cameras: parameters that are arrays, checked element by element.

Every parameter of a model (``fx, fy, cx, cy``, its own parameters, ``roll``, ``pitch``;
a ``Warped`` camera's homography) may be a number or an array: of shape ``(B,)`` for a
batch of ``B`` cameras, or 0-d for one camera whose parameters live in an array library
(torch tensors that record gradients). The arrays of one camera share one namespace,
one float dtype (float32 or float64) and one device; numbers broadcast against them.
``width`` and ``height`` stay shared Python ints.

Validation is array-aware: every element is checked against its parameter's domain on a
detached host copy (the arrays themselves are stored as given, so the autograd graph is
kept), and an error names the parameter, the index and the value (``fx[3] must lie in
(0, 1e+12] pixels ...; got -1``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import dtype_name, is_array, is_float_dtype, is_numpy, namespace, to_numpy
from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "Host",
    "array_parameters",
    "check_each",
    "finite",
    "first_bad",
    "indexed",
    "positive_up_to",
    "stack",
    "within",
]

#: Host copies (float64 NumPy) of a camera's array parameters, by name.
Host = dict[str, NDArray[np.float64]]


def array_parameters(
    model: str, values: Mapping[str, Any], item_ndim: Mapping[str, int] | None = None
) -> tuple[tuple[int, ...], Host]:
    """The batch shape of the array parameters among ``values``, and their host copies.

    Parameters
    ----------
    model : str
        The model's name, for messages.
    values : mapping
        Parameter name → number or array (as given to the constructor).
    item_ndim : mapping, optional
        Dimensions of one camera's value of a parameter (2 for a homography), 0 if absent.

    Returns
    -------
    batch_shape : tuple of int
        ``()`` when no parameter is an array of more than ``item_ndim`` dimensions,
        else ``(B,)``.
    host : dict
        float64 NumPy copies (cut from any autograd graph) of the array parameters.

    Raises
    ------
    InvalidTypeError
        For an array that is not float32 or float64, or arrays from two libraries.
    InvalidInputError
        For arrays of two dtypes, on two devices, of more than one batch dimension, or of
        two batch sizes.
    """
    items = item_ndim or {}
    arrays = {n: v for n, v in values.items() if is_array(v)}
    if not arrays:
        return (), {}
    try:
        xp = namespace(*arrays.values())
    except TypeError as error:
        kinds = sorted({type(v).__module__.split(".")[0] for v in arrays.values()})
        raise InvalidTypeError(
            f"the parameters of a {model} camera must be arrays of one library; got "
            f"{' and '.join(kinds)} arrays"
        ) from error
    dtypes: dict[str, str] = {}
    devices: dict[str, str] = {}
    shapes: dict[str, tuple[int, ...]] = {}
    for name, value in arrays.items():
        kind = dtype_name(xp, value.dtype)
        if not is_float_dtype(xp, value.dtype):
            raise InvalidTypeError(
                f"{name} must be a float32 or float64 array (a {model} camera's parameters "
                f"are real numbers); got dtype {kind}"
            )
        dtypes[name] = kind
        devices[name] = str(getattr(value, "device", "cpu"))
        ndim = items.get(name, 0)
        shape = tuple(int(n) for n in value.shape)
        if len(shape) < ndim or len(shape) > ndim + 1:
            expected = "(B,)" if ndim == 0 else f"(B, {', '.join('…' * ndim)})"
            raise InvalidInputError(
                f"{name} must be a number, a 0-d array or an array of shape {expected} "
                f"(a batch of B cameras); got shape {shape}"
            )
        shapes[name] = shape[: len(shape) - ndim]
    _same("dtype", dtypes, model)
    _same("device", devices, model)
    batched = {n: s for n, s in shapes.items() if s}
    sizes = {s[0] for s in batched.values()}
    if len(sizes) > 1:
        described = ", ".join(f"{n} has {s[0]}" for n, s in batched.items())
        raise InvalidInputError(
            f"the parameters of a {model} camera batch must have one length; {described}"
        )
    batch_shape = next(iter(batched.values())) if batched else ()
    host = {n: np.asarray(to_numpy(v), dtype=np.float64) for n, v in arrays.items()}
    return batch_shape, host


def _same(what: str, found: dict[str, str], model: str) -> None:
    kinds = sorted(set(found.values()))
    if len(kinds) > 1:
        described = ", ".join(f"{n} is {k}" for n, k in found.items())
        raise InvalidInputError(
            f"the array parameters of a {model} camera must share one {what}; {described}"
        )


def first_bad(good: NDArray[np.bool_]) -> tuple[int, ...] | None:
    """The index of the first False of ``good`` (None when every element is True)."""
    if bool(good.all()):
        return None
    flat = int(np.argmin(good.ravel()))
    return tuple(int(i) for i in np.unravel_index(flat, good.shape))


def indexed(name: str, index: tuple[int, ...]) -> str:
    """``name[i]`` (``name`` for a 0-d value)."""
    return f"{name}[{', '.join(str(i) for i in index)}]" if index else name


def check_each(
    name: str,
    value: Any,
    host: NDArray[np.float64] | None,
    scalar: Callable[[str, Any], float],
    good: Callable[[NDArray[np.float64]], NDArray[np.bool_]],
) -> Any:
    """``scalar(name, value)`` for a number; for an array, every element checked.

    ``good`` is the vectorised acceptance test of ``scalar`` (False for NaN). The first
    element it refuses is passed to ``scalar`` under the name ``name[i]``, which raises
    the parameter's own message. The array itself is returned unchanged (its graph kept).
    """
    if host is None:
        return scalar(name, value)
    with np.errstate(invalid="ignore"):
        ok = good(host)
    where = first_bad(ok)
    if where is None:
        return value
    element = float(host[where])
    scalar(indexed(name, where), element)
    raise InvalidInputError(  # scalar accepted what good refused: say so all the same
        f"{indexed(name, where)} is outside the domain of {name}; got {element:g}"
    )


def finite(v: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Elementwise finiteness (the acceptance test of ``check_finite``)."""
    out: NDArray[np.bool_] = np.isfinite(v)
    return out


@functools.cache
def within(low: float, high: float) -> Callable[[NDArray[np.float64]], NDArray[np.bool_]]:
    """The acceptance test of a closed range ``[low, high]`` (NaN refused; kept per range)."""

    def good(v: NDArray[np.float64]) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = np.isfinite(v) & (v >= low) & (v <= high)
        return out

    return good


@functools.cache
def positive_up_to(high: float) -> Callable[[NDArray[np.float64]], NDArray[np.bool_]]:
    """The acceptance test of ``(0, high]`` (NaN refused; kept per bound)."""

    def good(v: NDArray[np.float64]) -> NDArray[np.bool_]:
        out: NDArray[np.bool_] = np.isfinite(v) & (v > 0) & (v <= high)
        return out

    return good


def stack(cameras: Sequence[Any], *, like: Any = None) -> Any:
    """One camera of their model whose parameters are ``(B,)`` arrays: a batch.

    Parameters
    ----------
    cameras : sequence of Camera
        ``B ≥ 1`` single cameras of one model and one image size (plain cameras, or
        cameras whose parameters are 0-d arrays).
    like : array, optional
        An array whose namespace, float dtype and device the batch takes (a torch tensor
        on the GPU, say). Default: NumPy float64.

    Returns
    -------
    Camera
        A camera of the same model with ``batch_shape == (B,)``: ``batch[i]`` is (equal to)
        ``cameras[i]``; a ``Warped`` batch holds ``(B, 3, 3)`` homographies and a batch of
        its bases.

    Raises
    ------
    InvalidTypeError
        For something that is not a camera, or a ``like`` that is not a float array.
    InvalidInputError
        For no cameras, cameras of two models or two image sizes, or a batch among them.

    Examples
    --------
    >>> import pfields as pf
    >>> cams = [pf.Pinhole.from_degrees(64, 48, vfov_deg=v) for v in (40, 60, 90)]
    >>> batch = pf.stack(cams)
    >>> batch.batch_shape, len(batch), batch[1] == cams[1]
    ((3,), 3, True)
    """
    return _stack(cameras, like, lambda i: f"cameras[{i}]")


def _part(name: str, label: Callable[[int], str], i: int) -> str:
    """``the base of cameras[i]``: how errors name a camera inside camera ``i``."""
    return f"the {name} of {label(i)}"


def _stack(cameras: Sequence[Any], like: Any, label: Callable[[int], str]) -> Any:
    """[`stack`][pfields.cameras.stack], naming camera ``i`` ``label(i)`` in its errors."""
    from ._base import Camera

    if isinstance(cameras, Camera) or not isinstance(cameras, Sequence) or not cameras:
        raise InvalidInputError(
            f"cameras must be a non-empty sequence of cameras; got {type(cameras).__name__}"
        )
    first = cameras[0]
    for i, cam in enumerate(cameras):
        if not isinstance(cam, Camera):
            raise InvalidTypeError(f"{label(i)} must be a pfields camera; got {type(cam).__name__}")
        if type(cam) is not type(first):
            raise InvalidInputError(
                f"{label(i)} is a {cam.model} camera and {label(0)} a {first.model} one; "
                "a batch holds cameras of one model"
            )
        if (cam.width, cam.height) != (first.width, first.height):
            raise InvalidInputError(
                f"{label(i)} is {cam.width}×{cam.height} and {label(0)} "
                f"{first.width}×{first.height}; a batch shares one image size"
            )
        if cam.batch_shape:
            raise InvalidInputError(
                f"{label(i)} is a batch of {len(cam)}; stack single cameras "
                "(list(batch) gives them)"
            )
    if like is None:
        xp, dtype, device = namespace(np.empty(0)), np.float64, "cpu"
    else:
        if not is_array(like) and not isinstance(like, np.ndarray):
            raise InvalidTypeError(f"like must be an array; got {type(like).__name__}")
        xp = namespace(like) if is_array(like) else namespace(np.empty(0))
        dtype = like.dtype
        if not is_float_dtype(xp, dtype):
            raise InvalidTypeError(
                f"like must be a float32 or float64 array; got dtype {dtype_name(xp, dtype)}"
            )
        device = getattr(like, "device", "cpu")
    values: dict[str, Any] = {}
    for name in first._batch_fields():
        column = [getattr(cam, name) for cam in cameras]
        if isinstance(column[0], Camera):
            values[name] = _stack(column, like, functools.partial(_part, name, label))
        else:
            host = np.asarray([to_numpy(v) if is_array(v) else v for v in column], np.float64)
            if is_numpy(xp):
                values[name] = host.astype(dtype)
            else:
                values[name] = xp.asarray(host, dtype=dtype, device=device)
    return first.replace(**values)
