"""Array namespaces: how pfields meets NumPy, torch and the other array-API libraries.

The camera kernels are written once against the Python array API standard
(``docs/backends.md``); ``array-api-compat`` gives the namespace of their inputs. This
module holds the little pfields needs beyond it: telling an array from a number, the
namespace of a mix of both, and the few operations the standard leaves to each library
(detaching from the autograd graph, copying to the host).

A **number** is a Python or NumPy real scalar, or a 0-d NumPy array: pfields stores it
as a Python float (the NumPy scalar path). An **array** is anything else the array API
knows (NumPy arrays of one or more dimensions, torch tensors of any shape, CuPy, JAX).
"""

from __future__ import annotations

import numbers
from typing import Any

import array_api_compat as compat
import numpy as np

__all__ = [
    "NUMPY",
    "Array",
    "detach",
    "dtype_name",
    "fill_invalid",
    "is_array",
    "is_float_dtype",
    "is_numpy",
    "namespace",
    "requires_grad",
    "to_numpy",
]

#: An array of any array-API library (the standard has no static type for it).
Array = Any

#: The array-API namespace of NumPy (``array_api_compat.numpy``).
NUMPY: Any = compat.array_namespace(np.empty(0))


def is_array(value: object) -> bool:
    """Whether ``value`` is an array (not a number: NumPy scalars and 0-d ndarrays are numbers)."""
    if isinstance(value, np.ndarray):
        return value.ndim > 0
    if isinstance(value, np.generic | numbers.Number):
        return False
    return bool(compat.is_array_api_obj(value))


def namespace(*values: object) -> Any:
    """The array-API namespace of the arrays among ``values`` (NumPy's when there are none).

    Raises
    ------
    TypeError
        When the arrays come from different libraries (``array_api_compat``'s error).
    """
    arrays = [v for v in values if is_array(v)]
    return compat.array_namespace(*arrays) if arrays else NUMPY


def is_numpy(xp: Any) -> bool:
    """Whether ``xp`` is NumPy's namespace (the NumPy fast paths apply)."""
    return bool(compat.is_numpy_namespace(xp))


def detach(x: Any) -> Any:
    """``x`` cut from the autograd graph (torch, JAX); other arrays and numbers unchanged."""
    if compat.is_torch_array(x):
        return x.detach()
    if compat.is_jax_array(x):  # pragma: no cover - JAX is optional
        import jax

        return jax.lax.stop_gradient(x)
    return x


def requires_grad(x: Any) -> bool:
    """Whether ``x`` is a torch tensor that records gradients."""
    return bool(compat.is_torch_array(x) and x.requires_grad)


def to_numpy(x: Any) -> np.ndarray[Any, Any]:
    """A NumPy copy (or view) of ``x`` on the host, cut from any autograd graph."""
    if isinstance(x, np.ndarray):
        return x
    x = detach(x)
    if compat.is_torch_array(x):
        return np.asarray(x.cpu())
    if compat.is_cupy_array(x):  # pragma: no cover - CuPy is optional
        return np.asarray(x.get())
    return np.asarray(x)


def dtype_name(xp: Any, dtype: Any) -> str:
    """``"float32"``, ``"float64"``, or the library's own name of another dtype."""
    for name in ("float32", "float64"):
        if dtype == getattr(xp, name):
            return name
    return str(dtype).replace("torch.", "")


def is_float_dtype(xp: Any, dtype: Any) -> bool:
    """Whether ``dtype`` is float32 or float64 of namespace ``xp``."""
    return dtype_name(xp, dtype) in ("float32", "float64")


def fill_invalid(up: Any, latitude: Any, valid: Any) -> None:
    """NaN in the NumPy up vectors ``(..., 2)`` and latitudes ``(...)`` of the invalid pixels.

    Per component: ``copyto`` with the mask broadcast over the last axis costs a hundred
    times more (34 ms at 1280×720, more than the whole field).
    """
    if valid.all():
        return
    invalid = ~valid
    np.copyto(up[..., 0], np.nan, where=invalid)
    np.copyto(up[..., 1], np.nan, where=invalid)
    np.copyto(latitude, np.nan, where=invalid)
