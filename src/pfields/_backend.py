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

import importlib
import numbers
import sys
from types import ModuleType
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

#: NumPy's submodules that no array-API namespace has and no kernel uses. Importing
#: ``array_api_compat.numpy`` copies every name ``numpy`` lists, and so imports these:
#: f2py and testing alone are a fifth of ``import pfields`` (1.40 → 1.09 G instructions
#: without them), in every process — the command's, the fork server's, each Dask worker's.
_UNUSED_SUBMODULES = frozenset(
    {"char", "ctypeslib", "f2py", "polynomial", "rec", "strings", "testing"}
)


def _numpy_namespace() -> ModuleType:
    """``array_api_compat.numpy``, imported without NumPy's unused submodules.

    While it is imported, ``numpy`` lists (``dir``, ``__all__``) all its names but
    ``_UNUSED_SUBMODULES``; the namespace then finds those on first use (``xp.testing``
    imports ``numpy.testing`` then) and lists every name it would have listed. Already
    imported (before pfields), it is left as it is.
    """
    name = "array_api_compat.numpy"
    if name in sys.modules:
        return sys.modules[name]
    numpy: Any = np
    own = numpy.__dict__.get("__dir__")
    listed, everything = dir(numpy), list(numpy.__all__)
    numpy.__dir__ = lambda: [n for n in listed if n not in _UNUSED_SUBMODULES]
    numpy.__all__ = [n for n in everything if n not in _UNUSED_SUBMODULES]
    try:
        xp: Any = importlib.import_module(name)
    finally:
        if own is None:
            del numpy.__dir__
        else:
            numpy.__dir__ = own
        numpy.__all__ = everything
    skipped = sorted(_UNUSED_SUBMODULES & (set(listed) | set(everything)))

    def later(attribute: str) -> Any:
        if attribute in skipped:
            module = importlib.import_module(f"numpy.{attribute}")
            setattr(xp, attribute, module)
            return module
        raise AttributeError(f"module {name!r} has no attribute {attribute!r}")

    if not hasattr(xp, "__getattr__"):
        xp.__getattr__ = later
        if isinstance(getattr(xp, "__all__", None), list):
            xp.__all__ = sorted({*xp.__all__, *skipped})
    return xp  # type: ignore[no-any-return]


_numpy_namespace()
#: The array-API namespace of NumPy (``array_api_compat.numpy``).
NUMPY: Any = compat.array_namespace(np.empty(0))


def is_array(value: object) -> bool:
    """Whether ``value`` is an array (not a number: NumPy scalars and 0-d ndarrays are numbers)."""
    if type(value) is float:  # the common number first: ``numbers.Number`` is an ABC (slow)
        return False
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
    for v in values:  # the common case (NumPy arrays and floats) without compat's walk
        if type(v) is not np.ndarray and type(v) is not float:
            break
    else:
        return NUMPY
    arrays = [v for v in values if is_array(v)]
    if all(type(a) is np.ndarray for a in arrays):
        return NUMPY
    return compat.array_namespace(*arrays)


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
