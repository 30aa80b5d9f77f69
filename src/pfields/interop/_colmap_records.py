"""COLMAP's camera records: a ``cameras.txt`` line's numbers and a ``cameras.bin`` file's bytes.

The private half of [`pfields.interop.colmap_files`][pfields.interop.colmap_files]: the
validation of an ``(id, camera)`` pair, C's ``%.17g`` of a parameter, and the binary form
(little-endian: ``uint64`` count, then per camera ``uint32`` id, ``int32`` model id, ``uint64``
width and height, ``float64`` parameters), read without allocating for more cameras than the
bytes hold.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping

from ..cameras import Camera
from ..errors import InvalidInputError, InvalidTypeError, PFieldsError
from .colmap import COLMAP_MODEL_IDS, COLMAP_MODELS, ColmapCamera, camera_to_colmap

__all__ = ["UINT32", "binary_file", "checked", "from_binary", "number", "text_line"]

#: The largest camera id (``cameras.bin`` stores it as ``uint32``).
UINT32 = (1 << 32) - 1

_BY_ID = {i: name for name, i in COLMAP_MODEL_IDS.items()}


def checked(
    camera_id: object, camera: object, model: str | None = None
) -> tuple[int, ColmapCamera]:
    """A valid id and the COLMAP camera of ``camera`` (as ``model``, if given)."""
    if isinstance(camera_id, bool) or not isinstance(camera_id, int):
        raise InvalidTypeError(f"camera ids must be int; got {camera_id!r}")
    if not 0 <= camera_id <= UINT32:
        raise InvalidInputError(f"camera ids must lie in [0, {UINT32}]; got {camera_id}")
    if isinstance(camera, ColmapCamera):
        colmap = camera
    elif isinstance(camera, Camera):
        try:
            colmap = camera_to_colmap(camera, model=model)
        except PFieldsError as error:
            raise type(error)(f"camera {camera_id}: {error}") from None
    else:
        raise InvalidTypeError(
            f"camera {camera_id}: a ColmapCamera or a pfields camera; got {type(camera).__name__}"
        )
    if colmap.model not in COLMAP_MODEL_IDS:
        raise InvalidInputError(f"camera {camera_id}: unknown COLMAP model {colmap.model!r}")
    names = COLMAP_MODELS[colmap.model]
    if len(colmap.params) != len(names):
        raise InvalidInputError(
            f"camera {camera_id}: a {colmap.model} camera has {len(names)} parameters; got "
            f"{len(colmap.params)}"
        )
    sizes = (colmap.width, colmap.height)
    if not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 1 << 64 for v in sizes):
        raise InvalidInputError(f"camera {camera_id}: width and height must be ints in [0, 2⁶⁴)")
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in colmap.params):
        raise InvalidInputError(f"camera {camera_id}: parameters must be finite numbers")
    return camera_id, colmap


def number(value: float) -> str:
    """C's ``%.17g`` of ``value``, as COLMAP's text writer prints a parameter."""
    return f"{float(value):.17g}"


def text_line(camera_id: int, colmap: ColmapCamera) -> str:
    """The ``cameras.txt`` line of a checked camera."""
    params = " ".join(number(v) for v in colmap.params)
    return f"{camera_id} {colmap.model} {colmap.width} {colmap.height} {params}"


#: The bytes of a camera record before its parameters (id, model id, width, height).
_RECORD = struct.Struct("<IiQQ")
#: The fewest bytes a camera record can have (the model of fewest parameters).
_SMALLEST = _RECORD.size + 8 * min(len(n) for n in COLMAP_MODELS.values())


def from_binary(data: bytes) -> dict[int, tuple[ColmapCamera, str]]:
    """The cameras of ``cameras.bin``'s bytes, by id, each with its byte offset (``byte 8``)."""
    if len(data) < 8:
        raise InvalidInputError(f"byte 0: the camera count needs 8 bytes; the file has {len(data)}")
    (count,) = struct.unpack_from("<Q", data)
    room = (len(data) - 8) // _SMALLEST
    if count > room:
        raise InvalidInputError(
            f"byte 0: the file declares {count} cameras; its {len(data)} bytes hold at most {room}"
        )
    at = 8
    cameras: dict[int, tuple[ColmapCamera, str]] = {}
    for k in range(count):
        start = at
        if at + _RECORD.size > len(data):
            raise InvalidInputError(f"byte {at}: camera {k + 1} of {count} is truncated")
        camera_id, model_id, width, height = _RECORD.unpack_from(data, at)
        model = _BY_ID.get(model_id)
        if model is None:
            raise InvalidInputError(
                f"byte {at + 4}: camera {camera_id} has an unknown model id {model_id} "
                f"(COLMAP's are 0 to {max(_BY_ID)})"
            )
        at += _RECORD.size
        n = len(COLMAP_MODELS[model])
        if at + 8 * n > len(data):
            raise InvalidInputError(
                f"byte {at}: the {n} parameters of camera {camera_id} ({model}) are truncated"
            )
        params = struct.unpack_from(f"<{n}d", data, at)
        at += 8 * n
        if camera_id in cameras:
            raise InvalidInputError(
                f"byte {start}: camera {camera_id} again (first at {cameras[camera_id][1]})"
            )
        cameras[camera_id] = (ColmapCamera(model, width, height, params), f"byte {start}")
    if at != len(data):
        raise InvalidInputError(f"byte {at}: {len(data) - at} bytes after the last camera")
    return cameras


def binary_file(cameras: Mapping[int, ColmapCamera]) -> bytes:
    """The bytes of ``cameras.bin`` holding ``cameras`` (checked, in the order given)."""
    chunks = [struct.pack("<Q", len(cameras))]
    for camera_id, c in cameras.items():
        chunks.append(_RECORD.pack(camera_id, COLMAP_MODEL_IDS[c.model], c.width, c.height))
        chunks.append(struct.pack(f"<{len(c.params)}d", *c.params))
    return b"".join(chunks)
