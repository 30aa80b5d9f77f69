"""The fuzz harness: the public functions, one call under watch, the invariants of results.

``public_callables()`` lists every public function and class of pfields (the ``__all__``
of its public modules) and the public methods of its cameras, fields and transforms; a
function added to an ``__all__`` is fuzzed without any change here. ``call`` runs one
call and turns what it finds into an assertion: an exception that is not a
``PFieldsError`` (an *escape*), a result that breaks an invariant (NaN, zero or non-unit
up vectors where valid, ``|latitude| > π/2``, NaN missing where invalid), or an input
array the call modified.
"""

from __future__ import annotations

import collections
import dataclasses
import importlib
import inspect
import itertools
import json
import math
import os
import pkgutil
import traceback
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

import pfields as pf

#: Public modules left out of the discovery, and why.
SKIPPED_MODULES = {
    "pfields.cli": "the command line: argument parsing (tests/cli, issue 14 item 5)",
    "pfields.__main__": "python -m pfields",
    "pfields.torch": "the optional torch layer (tensors in, its own tests)",
    "pfields.testing": "test helpers: assertions raise AssertionError by design",
}


def public_modules() -> list[str]:
    """``pfields``, its modules and packages without a leading underscore, and the modules
    their ``__all__`` lists (``pfields.interop.geocalib``, ...): their ``__all__`` is the API.
    A new module is discovered without any change here."""
    names = ["pfields"] + [
        f"pfields.{m.name}"
        for m in pkgutil.iter_modules(pf.__path__)
        if not m.name.startswith("_") and f"pfields.{m.name}" not in SKIPPED_MODULES
    ]
    k = 0
    while k < len(names):
        module = importlib.import_module(names[k])
        for n in getattr(module, "__all__", ()):
            obj = getattr(module, n, None)
            listed = inspect.ismodule(obj) and obj.__name__.startswith("pfields.")
            if listed and obj.__name__ not in names and obj.__name__ not in SKIPPED_MODULES:
                names.append(obj.__name__)
        k += 1
    return names


#: Public names not fuzzed with generated arguments, and why.
EXCLUDED = {
    "pfields.cameras.register_model": "changes the global registry (see test_registry.py)",
    "pfields.cameras.unregister_model": "changes the global registry (see test_registry.py)",
    "pfields.calibration.ModelCalibration": "plugin interface (calibrate is fuzzed)",
    "PerspectiveField.unchecked": "documented as unchecked: trusts its input",
}

#: Exceptions allowed besides PFieldsError, by kind of argument: the operating system's
#: answer about a path (missing, a folder, no permission, a name too long).
OS_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError, OSError)


@dataclasses.dataclass(frozen=True)
class Public:
    """One public callable: its name, the object, and (for methods) how to get a receiver."""

    name: str
    function: Callable[..., Any]
    receiver: str | None = None  # "camera:<model>", "field", "transform:<class>"
    takes_paths: bool = False

    def __repr__(self) -> str:
        return self.name


def _is_public_callable(obj: Any) -> bool:
    """Functions and concrete classes (not exceptions, type aliases or abstract bases)."""
    if inspect.isfunction(obj):
        return True
    return (
        inspect.isclass(obj) and not issubclass(obj, BaseException) and not inspect.isabstract(obj)
    )


def _takes_paths(function: Callable[..., Any]) -> bool:
    try:
        names = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False
    return any(
        n in names
        for n in ("path", "pred", "gt", "mask_dir", "panorama_dir", "out_dir", "items", "paths")
    )


def _methods(cls: type, prefix: str, receiver: str) -> Iterator[Public]:
    for name, member in inspect.getmembers(cls):
        if name.startswith("_") or f"{prefix}.{name}" in EXCLUDED:
            continue
        raw = inspect.getattr_static(cls, name, None)
        if isinstance(raw, property) or not callable(member):
            continue
        if isinstance(raw, classmethod | staticmethod):
            yield Public(f"{prefix}.{name}", member, None, _takes_paths(member))
        else:
            yield Public(f"{prefix}.{name}", member, receiver, _takes_paths(member))


def public_callables() -> list[Public]:
    """Every public function, class and method of pfields, once each."""
    out: dict[int, Public] = {}
    excluded: set[int] = set()
    for module_name in public_modules():
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            qualified = f"{module_name}.{name}"
            if qualified in EXCLUDED:
                excluded.add(id(obj))
            if not _is_public_callable(obj) or id(obj) in out or id(obj) in excluded:
                continue
            out[id(obj)] = Public(qualified, obj, None, _takes_paths(obj))
    found = list(out.values())
    for model, cls in sorted(pf.cameras.MODELS.items()):
        found.extend(_methods(cls, f"{cls.__name__}[{model}]", f"camera:{model}"))
    found.extend(_methods(pf.PerspectiveField, "PerspectiveField", "field"))
    found.append(Public("PerspectiveField.__getitem__", pf.PerspectiveField.__getitem__, "field"))
    from pfields import transforms as tr

    for cls in (
        tr.Crop,
        tr.HFlip,
        tr.VFlip,
        tr.Rot90,
        tr.Resize,
        tr.Rotate,
        tr.Homography,
        tr.Compose,
    ):
        for method in ("image", "field", "camera", "points", "inverse", "bind"):
            found.append(
                Public(
                    f"{cls.__name__}.{method}", getattr(cls, method), f"transform:{cls.__name__}"
                )
            )
    return sorted(found, key=lambda p: p.name)


# -- invariants of results -----------------------------------------------------------------


def field_problems(field: pf.PerspectiveField) -> list[str]:
    """What is wrong with a field (empty when it keeps every invariant)."""
    up, lat, valid = field.up, field.latitude, field.valid
    problems = []
    if up.shape != (*lat.shape, 2) or valid.shape != lat.shape:
        return [f"shapes disagree: up {up.shape}, latitude {lat.shape}, valid {valid.shape}"]
    if up.dtype != lat.dtype or up.dtype not in (np.float32, np.float64):
        problems.append(f"dtypes: up {up.dtype}, latitude {lat.dtype}")
    if valid.dtype != np.bool_:
        problems.append(f"valid has dtype {valid.dtype}")
    if any(a.flags.writeable for a in (up, lat, valid)):
        problems.append("the field's arrays are writeable")
    v = valid
    u = up[v].astype(np.float64)
    if not np.isfinite(u).all() or not np.isfinite(lat[v]).all():
        problems.append("NaN or infinite values where valid")
    norm = np.hypot(u[..., 0], u[..., 1])
    tol = 1e-12 if up.dtype == np.float64 else 1e-6
    if u.size and np.nanmax(np.abs(norm - 1)) > tol:
        problems.append(
            f"non-unit up where valid (|norm − 1| up to {np.nanmax(np.abs(norm - 1)):g})"
        )
    with np.errstate(invalid="ignore"):
        if (np.abs(lat[v]) > math.pi / 2).any():
            problems.append(f"|latitude| up to {np.nanmax(np.abs(lat[v])):g} > π/2 where valid")
    if not (np.isnan(up[~v]).all() and np.isnan(lat[~v]).all()):
        problems.append("invalid pixels that do not hold NaN")
    return problems


def camera_problems(camera: pf.Camera) -> list[str]:
    """A camera pfields returns must survive its own validation and a dict round trip."""
    try:
        again = pf.camera_from_dict(pf.dict_from_camera(camera))
    except pf.PFieldsError as error:
        return [f"a returned camera fails its own validation: {error}"]
    if again != camera:
        return ["a returned camera does not survive dict_from_camera/camera_from_dict"]
    return []


def result_problems(value: Any, depth: int = 0) -> list[str]:
    """Problems of every field and camera inside a result (tuples, dicts, dataclasses)."""
    if depth > 4:
        return []
    if isinstance(value, pf.PerspectiveField):
        return field_problems(value)
    if isinstance(value, pf.Camera):
        return camera_problems(value)
    if isinstance(value, tuple | list):
        return [p for v in value[:8] for p in result_problems(v, depth + 1)]
    if isinstance(value, dict):
        return [p for v in list(value.values())[:8] for p in result_problems(v, depth + 1)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return [
            p
            for f in dataclasses.fields(value)
            for p in result_problems(getattr(value, f.name, None), depth + 1)
        ]
    return []


# -- inputs untouched ----------------------------------------------------------------------


def _arrays(value: Any, depth: int = 0) -> Iterator[np.ndarray]:
    if depth > 3:
        return
    if isinstance(value, np.ndarray):
        yield value
    elif isinstance(value, list | tuple):
        for v in value[:16]:
            yield from _arrays(v, depth + 1)
    elif isinstance(value, dict):
        for v in list(value.values())[:16]:
            yield from _arrays(v, depth + 1)


def snapshot(args: tuple[Any, ...], kwargs: dict[str, Any]) -> list[tuple[np.ndarray, Any, bool]]:
    out = []
    for arr in _arrays([*args, *kwargs.values()]):
        out.append(
            (arr, arr.copy() if arr.dtype != object else list(arr.flat), arr.flags.writeable)
        )
    return out


def modified(saved: list[tuple[np.ndarray, Any, bool]]) -> list[str]:
    problems = []
    for arr, copy, writeable in saved:
        if arr.flags.writeable != writeable:
            problems.append(f"the writeable flag of an input array {arr.shape} changed")
        if arr.dtype == object:
            continue
        if not np.array_equal(arr, copy, equal_nan=arr.dtype.kind in "fc"):
            problems.append(
                f"an input array of shape {arr.shape} and dtype {arr.dtype} was modified"
            )
    return problems


# -- one call ------------------------------------------------------------------------------


class Survey:
    """Counts of examples and, in survey mode, the escapes found instead of failing."""

    def __init__(self) -> None:
        self.examples: collections.Counter[str] = collections.Counter()
        self.escapes: dict[str, dict[str, Any]] = {}
        self.path = os.environ.get("PFIELDS_FUZZ_SURVEY")

    def record(self, name: str, kind: str, detail: str, where: str, example: str) -> bool:
        """Record an escape; True when in survey mode (the caller should not fail)."""
        key = f"{name} | {kind} | {where}"
        entry = self.escapes.setdefault(key, {"count": 0, "detail": detail, "example": example})
        entry["count"] += 1
        return self.path is not None

    def write(self) -> None:
        if self.path:
            data = {"examples": dict(self.examples), "escapes": self.escapes}
            Path(self.path).write_text(json.dumps(data, indent=1, sort_keys=True))


SURVEY = Survey()


def _where(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    for frame in reversed(frames):
        if "/pfields/" in frame.filename or "site-packages" not in frame.filename:
            return f"{Path(frame.filename).name}:{frame.lineno}"
    return "?"


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) < 300 else text[:300] + "…"


def call(
    public: Public,
    args: tuple[Any, ...],
    kwargs: dict[str, Any],
    check: Callable[[Any], list[str]] | None = None,
) -> Any:
    """Call ``public``; fail (or, in survey mode, record) on an escape or a broken invariant."""
    SURVEY.examples[public.name] += 1
    saved = snapshot(args, kwargs)
    example = f"{public.name}(*{_short(args)}, **{_short(kwargs)})"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            warnings.simplefilter("ignore", UserWarning)
            result = public.function(*args, **kwargs)
            if isinstance(result, Iterator) and not isinstance(result, np.ndarray):
                result = list(itertools.islice(result, 8))  # run lazy results too
    except pf.PFieldsError:
        result = _RAISED
    except OS_ERRORS as error:
        if not public.takes_paths or isinstance(error, BlockingIOError):
            _escape(public, error, example)
        result = _RAISED
    except Exception as error:
        _escape(public, error, example)
        result = _RAISED
    problems = modified(saved)
    if result is not _RAISED:
        problems += result_problems(result)
        if check is not None:
            problems += check(result)
    if problems and not SURVEY.record(
        public.name, "invariant", "; ".join(problems), problems[0][:60], example
    ):
        raise AssertionError(f"{example}: {'; '.join(problems)}")
    return result


def _escape(public: Public, error: BaseException, example: str) -> None:
    kind = type(error).__name__
    where = _where(error)
    if not SURVEY.record(public.name, kind, str(error)[:200], where, example):
        raise AssertionError(f"escape: {example} raised {kind} at {where}: {error}") from error


_RAISED: Any = object()
RAISED = _RAISED
