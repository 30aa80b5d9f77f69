"""Field and camera files as the ecosystem writes them, read into pfields objects.

[`load_any_field`][pfields.interop.files.load_any_field] reads, by content:

- a pfields field file ([`pfields.save_field`][pfields.save_field]): checked by
  [`pfields.load_field`][pfields.load_field];
- a plain ``np.savez(up=..., latitude=...)``: ``up (H, W, 2)`` unit vectors in pixel axes
  (x right, y down), ``latitude (H, W)`` in **radians**, optional ``valid (H, W)`` bool;
  other members are ignored;
- the official network's output (``PerspectiveFields.inference``) saved with ``np.savez``
  or ``torch.save``: ``pred_gravity_original (2, H, W)`` (up vectors, channel first),
  ``pred_latitude_original (H, W)`` in degrees, or in radians when
  ``pred_latitude_original_mode`` is ``"rad"`` (theirs is ``"deg"``); their ground truth
  ``gt_gravity_original``, ``gt_latitude_original`` likewise;
- a ``torch.save`` dict (``.pt``/``.pth``) of tensors in any layout above (a leading batch
  dimension of 1 is dropped); needs PyTorch.

Only the members a layout needs are read; each ``.npz`` member's declared shape and type
are checked against the others' before it is decompressed (a file's memory stays a small
multiple of its field). Anything else is refused with a message that names the keys
found and the layouts read. The official layout is the one of
``perspective2d/modeling/persformer_heads`` (``gravity_head.py``: unit vectors,
``F.normalize`` over the channel; ``latitude_head.py``: ``rad2deg(asin(...))`` with mode
``"deg"``); see [`pfields.interop.perspective2d`][pfields.interop.perspective2d].
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._checks import check_path
from ..cameras import Camera, camera_from_dict
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from ..fields import PerspectiveField
from ..io import load_camera, load_field
from .perspective2d import field_from_prediction

__all__ = ["FIELD_SUFFIXES", "MAX_PIXELS", "load_any_camera", "load_any_field"]

PathLike = str | os.PathLike[str]

#: Suffixes of the files ``load_any_field`` reads (a folder's fields are the files with these).
FIELD_SUFFIXES = (".npz", ".pt", ".pth")
#: Largest field read (pixels): 2**28, as for images.
MAX_PIXELS = 1 << 28
#: Largest camera JSON file read (bytes).
MAX_CAMERA_BYTES = 1 << 20

_PLAIN = ("up", "latitude")
_OFFICIAL = ("pred_", "gt_")
_LAYOUTS = (
    "a pfields field file (up, latitude, valid, metadata); "
    "a plain up (H, W, 2) + latitude (H, W) in radians [+ valid]; "
    "the official network's pred_gravity_original (2, H, W) + pred_latitude_original (H, W) "
    "(or gt_...)"
)

Getter = Callable[[str], NDArray[Any]]


def load_any_field(path: PathLike) -> PerspectiveField:
    """A [`PerspectiveField`][pfields.PerspectiveField] from any field file the module reads.

    Parameters
    ----------
    path : str or PathLike
        A ``.npz`` (pfields, plain or official keys) or a ``torch.save`` file, recognised by
        content (see the module docstring for the layouts and units).

    Returns
    -------
    PerspectiveField, shape (H, W)
        float32 or float64 as stored (float16 is widened to float32); pixels with
        non-finite values are invalid unless a ``valid`` mask says otherwise (then they
        are refused).

    Raises
    ------
    FileFormatError
        A file in no layout read here (the message lists the keys found), with wrong
        shapes, types or units, or a torch file without PyTorch installed.
    OSError
        A missing or unreadable file.

    Examples
    --------
    >>> import numpy as np, os, tempfile, pfields as pf
    >>> from pfields.interop.files import load_any_field
    >>> path = os.path.join(tempfile.mkdtemp(), "plain.npz")
    >>> up = np.zeros((2, 3, 2)); up[..., 1] = -1
    >>> np.savez(path, up=up, latitude=np.zeros((2, 3)))
    >>> load_any_field(path).shape
    (2, 3)
    """
    p = check_path("path", path)
    if p.exists() and not p.is_file():
        raise FileFormatError(f"{p}: not a regular file")
    with p.open("rb") as handle:
        magic = handle.read(4)
    if magic == b"PK\x03\x04" and not _is_torch_zip(p):
        return _from_npz(p)
    if magic[:2] == b"\x80\x02" or magic == b"PK\x03\x04":  # legacy pickle or torch's zip
        return _from_torch(p)
    raise FileFormatError(f"{p}: not a readable .npz field file (nor a torch.save file)")


def load_any_camera(path: PathLike) -> Camera:
    """A camera from a JSON file or from the metadata of a pfields field file.

    The JSON is [`pfields.dict_from_camera`][pfields.dict_from_camera]'s output.

    Raises
    ------
    FileFormatError
        Not JSON, too large (over 1 MiB), nested too deep, not a camera description, or a
        field file that stores no camera.
    """
    p = check_path("path", path)
    if p.exists() and not p.is_file():  # a folder, or a FIFO that would block
        raise FileFormatError(f"{p}: not a regular file")
    with p.open("rb") as handle:
        head = handle.read(4)
    if head == b"PK\x03\x04":
        camera = load_camera(p)
        if camera is None:
            raise FileFormatError(f"{p}: this field file stores no camera")
        return camera
    if p.stat().st_size > MAX_CAMERA_BYTES:
        raise FileFormatError(f"{p}: larger than {MAX_CAMERA_BYTES} bytes; not a camera file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, RecursionError) as error:
        reason = "nested too deep" if isinstance(error, RecursionError) else str(error)
        raise FileFormatError(f"{p}: not a JSON camera description ({reason})") from None
    try:
        return camera_from_dict(data)
    except (PFieldsError, RecursionError) as error:
        raise FileFormatError(f"{p}: {error}") from None


# -- layouts --------------------------------------------------------------------------------------


def _from_layout(path: Path, keys: set[str], get: Getter) -> PerspectiveField:
    """The field of whichever layout ``keys`` hold (``get`` reads one array)."""
    try:
        for prefix in _OFFICIAL:
            names = (f"{prefix}gravity_original", f"{prefix}latitude_original")
            if set(names) <= keys:
                mode = _mode(path, keys, get, f"{prefix}latitude_original_mode")
                gravity = _squeeze(get(names[0]), 3)
                latitude = _squeeze(get(names[1]), 2)
                if mode == "deg":
                    return field_from_prediction(gravity, latitude)
                return field_from_prediction(gravity, np.degrees(latitude))
        if set(_PLAIN) <= keys:
            valid = get("valid") if "valid" in keys else None
            return PerspectiveField(get("up"), get("latitude"), valid)
    except (InvalidInputError, InvalidTypeError) as error:
        raise FileFormatError(f"{path}: {error}") from None
    found = ", ".join(sorted(keys)) or "none"
    raise FileFormatError(f"{path}: missing keys; found ({found}), pfields reads {_LAYOUTS}")


def _mode(path: Path, keys: set[str], get: Getter, name: str) -> str:
    if name not in keys:
        return "deg"  # the official heads' only mode
    mode = str(np.asarray(get(name)).squeeze())
    if mode not in ("deg", "rad"):
        raise FileFormatError(f"{path}: {name} must be 'deg' or 'rad'; got {mode!r}")
    return mode


def _squeeze(array: NDArray[Any], ndim: int) -> NDArray[Any]:
    """Drop leading batch dimensions of length 1 (a batch of one image)."""
    while array.ndim > ndim and array.shape[0] == 1:
        array = array[0]
    return array


def _float(path: Path, name: str, array: NDArray[Any]) -> NDArray[Any]:
    """Float arrays as stored (float16 widened); ``valid`` must be bool; nothing else."""
    if name == "valid" or name.endswith("_mode"):
        return array
    if array.dtype.kind != "f":
        raise FileFormatError(f"{path}: {name} must hold floats; got dtype {array.dtype}")
    return array.astype(np.float32) if array.dtype == np.float16 else array


# -- .npz -----------------------------------------------------------------------------------------


def _from_npz(path: Path) -> PerspectiveField:
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as error:
        raise FileFormatError(f"{path}: not a readable .npz ({error})") from None
    with archive:
        members = {
            info.filename[:-4]: info
            for info in archive.infolist()
            if info.filename.endswith(".npy")
        }
        keys = set(members)
        if "metadata" in keys and set(_PLAIN) <= keys and _has_conventions(path, archive, members):
            return load_field(path)
        headers: dict[str, tuple[tuple[int, ...], np.dtype[Any]]] = {}

        def get(name: str) -> NDArray[Any]:
            shape, dtype, offset = _npy_header(path, archive, members[name])
            _check_bounds(path, name, shape, headers)
            headers[name] = (shape, dtype)
            with archive.open(members[name]) as handle:
                handle.read(offset)
                data = handle.read(int(np.prod(shape, dtype=np.int64)) * dtype.itemsize)
            array = np.frombuffer(data, dtype=dtype).reshape(shape).copy()
            return _float(path, name, array)

        return _from_layout(path, keys, get)


def _has_conventions(path: Path, archive: zipfile.ZipFile, members: dict[str, Any]) -> bool:
    """Whether the ``metadata`` member is pfields' JSON (then ``load_field`` checks the file)."""
    shape, dtype, offset = _npy_header(path, archive, members["metadata"])
    if dtype.kind != "U" or shape != () or dtype.itemsize > 4 * MAX_CAMERA_BYTES:
        return False
    with archive.open(members["metadata"]) as handle:
        handle.read(offset)
        text = str(np.frombuffer(handle.read(dtype.itemsize), dtype=dtype)[0])
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError):
        return True  # pfields-like: let load_field report it
    return isinstance(meta, dict) and "conventions" in meta


def _npy_header(
    path: Path, archive: zipfile.ZipFile, info: zipfile.ZipInfo
) -> tuple[tuple[int, ...], np.dtype[Any], int]:
    """Shape, dtype and data offset of a member, read before anything is decompressed."""
    fmt = np.lib.format
    name = info.filename[:-4]
    try:
        with archive.open(info) as handle:
            version = fmt.read_magic(handle)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(handle)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = fmt.read_array_header_2_0(handle)
            else:
                raise ValueError(f"unknown .npy version {version}")
            offset = handle.tell()
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as error:
        raise FileFormatError(
            f"{path}: member {name!r} is not a readable array ({error})"
        ) from None
    if dtype.hasobject or fortran:
        raise FileFormatError(f"{path}: {name} must be a C-ordered array of numbers")
    size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if info.file_size != offset + size:
        raise FileFormatError(
            f"{path}: member {name!r} declares {shape} {dtype} but holds "
            f"{info.file_size - offset} bytes"
        )
    return tuple(int(n) for n in shape), dtype, offset


def _check_bounds(
    path: Path,
    name: str,
    shape: tuple[int, ...],
    read: Mapping[str, tuple[tuple[int, ...], np.dtype[Any]]],
) -> None:
    """Refuse, before decompressing it, a member far larger than a field or than the others."""
    if name.endswith("_mode"):
        if int(np.prod(shape, dtype=np.int64)) > 1:
            raise FileFormatError(f"{path}: {name} must be one string; got shape {shape}")
        return
    pixels = int(np.prod(shape, dtype=np.int64)) // (2 if "gravity" in name or name == "up" else 1)
    if pixels > MAX_PIXELS:
        raise FileFormatError(f"{path}: {name} declares {shape}, more than {MAX_PIXELS} pixels")
    for other, (other_shape, _) in read.items():
        other_pixels = int(np.prod(other_shape, dtype=np.int64))
        other_pixels //= 2 if "gravity" in other or other == "up" else 1
        if not other.endswith("_mode") and pixels != other_pixels:
            raise FileFormatError(
                f"{path}: {name} has shape {shape}, which does not match {other} {other_shape}"
            )


# -- torch ----------------------------------------------------------------------------------------


def _is_torch_zip(path: Path) -> bool:
    try:
        with zipfile.ZipFile(path) as archive:
            return any(n.endswith("/data.pkl") or n == "data.pkl" for n in archive.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def _from_torch(path: Path) -> PerspectiveField:
    try:
        import torch
    except ImportError:
        raise FileFormatError(
            f"{path}: a torch.save file; reading it needs PyTorch: pip install 'pfields[torch]'"
        ) from None
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises UnpicklingError, RuntimeError, ...
        lines = str(error).strip().splitlines()
        raise FileFormatError(
            f"{path}: not a readable torch.save file of tensors ({lines[0] if lines else error})"
        ) from None
    if isinstance(obj, (list, tuple)) and len(obj) == 1:
        obj = obj[0]  # a batch of one prediction
    if not isinstance(obj, Mapping):
        raise FileFormatError(
            f"{path}: a torch.save file of a {type(obj).__name__}; a field is a dict of tensors"
        )
    arrays: dict[str, NDArray[Any]] = {}
    for key, value in obj.items():
        if isinstance(value, torch.Tensor):
            arrays[str(key)] = value.detach().cpu().numpy()
        elif isinstance(value, str):
            arrays[str(key)] = np.array(value)

    def get(name: str) -> NDArray[Any]:
        return _float(path, name, arrays[name])

    return _from_layout(path, set(arrays), get)
