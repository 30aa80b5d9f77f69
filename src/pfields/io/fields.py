"""Field files: Perspective Fields as ``.npz`` with JSON metadata.

A field file holds the arrays ``up (H, W, 2)``, ``latitude (H, W)``, ``valid (H, W)``
and ``metadata``, a JSON string with the conventions id, the units, the pfields version
and, when known, the camera
([`pfields.cameras.dict_from_camera`][pfields.cameras.dict_from_camera]). Loading checks
all of it; nothing is silently reinterpreted.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._version import __version__
from ..cameras import Camera, camera_from_dict, dict_from_camera
from ..conventions import CONVENTIONS_ID
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField, check_field

__all__ = ["load_camera", "load_field", "load_metadata", "save_field"]

_KEYS = ("up", "latitude", "valid", "metadata")
_UNITS = {"up": "unit vector, pixel axes (x right, y down)", "latitude": "radians"}

PathLike = str | os.PathLike[str]


def save_field(
    path: PathLike,
    field: PerspectiveField,
    *,
    camera: Camera | None = None,
    metadata: dict[str, Any] | None = None,
    compress: bool = False,
) -> Path:
    """Write a field (and optionally its camera) to an ``.npz`` file.

    Parameters
    ----------
    path : str or PathLike
        Destination; ``.npz`` is appended when missing.
    field : PerspectiveField
        Any shape.
    camera : Camera, optional
        The camera the field belongs to, stored in the metadata.
    metadata : dict, optional
        Extra JSON-serialisable entries, stored under ``"user"``.
    compress : bool, optional
        Use ``numpy.savez_compressed`` (smaller, slower).

    Returns
    -------
    Path
        The path written.
    """
    check_field(field)
    meta: dict[str, Any] = {
        "conventions": CONVENTIONS_ID,
        "units": _UNITS,
        "pfields_version": __version__,
        "camera": None if camera is None else dict_from_camera(camera),
    }
    if metadata is not None:
        meta["user"] = metadata
    try:
        text = json.dumps(meta)
    except TypeError as error:
        raise InvalidInputError(f"metadata must be JSON-serialisable: {error}") from error
    out = Path(path)
    if out.suffix != ".npz":
        out = out.with_name(out.name + ".npz")
    save = np.savez_compressed if compress else np.savez
    save(out, up=field.up, latitude=field.latitude, valid=field.valid, metadata=np.array(text))
    return out


def _read(path: PathLike) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    p = Path(path)
    if p.is_file() and not zipfile.is_zipfile(p):
        raise FileFormatError(f"{p}: not a readable .npz field file (not a zip archive)")
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise
    except Exception as error:
        raise FileFormatError(f"{p}: not a readable .npz field file ({error})") from error
    missing = [k for k in _KEYS if k not in arrays]
    if missing:
        raise FileFormatError(
            f"{p}: missing keys {missing}; a field file has {list(_KEYS)}, found {sorted(arrays)}"
        )
    try:
        meta = json.loads(str(arrays["metadata"]))
    except ValueError as error:
        raise FileFormatError(f"{p}: metadata is not valid JSON ({error})") from error
    if not isinstance(meta, dict) or meta.get("conventions") != CONVENTIONS_ID:
        found = meta.get("conventions") if isinstance(meta, dict) else meta
        raise FileFormatError(
            f"{p}: conventions id {found!r} is not pfields' {CONVENTIONS_ID!r}; "
            "convert the file with the tool that wrote it"
        )
    return arrays, meta


def _conforming_field(arrays: dict[str, NDArray[Any]]) -> PerspectiveField | None:
    """The field of arrays that already satisfy every invariant, checked in a few passes.

    What [`save_field`][pfields.io.fields.save_field] writes conforms: ``up (..., 2)`` and
    ``latitude (...)`` of one dtype, float32 or float64; ``valid`` bool of the same
    shape; NaN exactly where ``valid`` is False (in the latitude and both up components);
    ``|latitude| ≤ π/2`` (rounded to the dtype) and ``|‖up‖ − 1| ≤ 6 eps`` where valid.
    Then the constructor would change nothing (it renormalises only vectors with
    ``|hypot(up) − 1| > 8 eps``; the 2 eps between the two bounds cover any difference
    between its ``np.hypot`` and the complex modulus used here), so the arrays are
    wrapped as they are. Returns ``None`` when any check fails: the caller then runs the
    constructor, which repairs or refuses.
    """
    up, lat, valid = arrays["up"], arrays["latitude"], arrays["valid"]
    dtype = lat.dtype
    if (
        dtype not in (np.float32, np.float64)
        or up.dtype != dtype
        or valid.dtype != np.bool_
        or up.ndim == 0
        or up.shape != (*lat.shape, 2)
        or valid.shape != lat.shape
    ):
        return None
    tolerance = 6 * float(np.finfo(dtype).eps)
    half_pi = dtype.type(np.pi / 2)  # the constructor's clip bound in this dtype
    # ‖up‖ as the modulus of up seen as complex numbers: one pass (np.load's arrays are
    # C-contiguous; anything else is copied first). NaN in either component gives NaN.
    norm = np.abs(np.ascontiguousarray(up).view(_COMPLEX[dtype])[..., 0])
    if lat.size and valid.all():
        # Every pixel valid (most fields): four reductions, no temporaries. max and min
        # propagate NaN, every comparison with NaN is False, and inf fails the bounds.
        return (
            PerspectiveField.unchecked(up, lat, valid)
            if -half_pi <= lat.min()
            and lat.max() <= half_pi
            and 1 - tolerance <= norm.min()
            and norm.max() <= 1 + tolerance
            else None
        )
    invalid = ~valid
    if not (
        np.array_equal(np.isnan(lat), invalid)
        and np.array_equal(np.isnan(up[..., 0]), invalid)
        and np.array_equal(np.isnan(up[..., 1]), invalid)
    ):
        return None
    # NaN (at invalid pixels) fails every comparison; inf fails the bounds.
    if (
        (norm > 1 + tolerance).any()
        or (norm < 1 - tolerance).any()
        or (lat > half_pi).any()
        or (lat < -half_pi).any()
    ):
        return None
    return PerspectiveField.unchecked(up, lat, valid)


_COMPLEX = {np.dtype(np.float32): np.complex64, np.dtype(np.float64): np.complex128}


def load_field(path: PathLike) -> PerspectiveField:
    """Read a field written by [`save_field`][pfields.io.fields.save_field].

    A file that satisfies every invariant (every file ``save_field`` writes) is checked
    with a few vectorised passes and used as it is; any other goes through the
    [`PerspectiveField`][pfields.PerspectiveField] constructor, which renormalises up
    vectors, or refuses — the result is the same either way, only faster.

    Raises
    ------
    FileFormatError
        Wrong keys, shapes, dtypes or conventions id.
    """
    arrays, _ = _read(path)
    fast = _conforming_field(arrays)
    if fast is not None:
        return fast
    try:
        return PerspectiveField(arrays["up"], arrays["latitude"], arrays["valid"])
    except (InvalidInputError, InvalidTypeError) as error:
        raise FileFormatError(f"{path}: {error}") from error


def load_metadata(path: PathLike) -> dict[str, Any]:
    """The JSON metadata of a field file, as a dict."""
    return _read(path)[1]


def load_camera(path: PathLike) -> Camera | None:
    """The camera stored in a field file, or ``None`` when none was saved."""
    description = load_metadata(path).get("camera")
    return None if description is None else camera_from_dict(description)
