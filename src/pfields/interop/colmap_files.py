"""COLMAP's camera files: ``cameras.txt``, ``cameras.bin`` and the lines of ``cameras.txt``.

A line of ``cameras.txt`` is ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` (``#`` starts a
comment line); ``cameras.bin`` is COLMAP's binary form (little-endian: ``uint64`` count, then
per camera ``uint32`` id, ``int32`` model id, ``uint64`` width and height, ``float64``
parameters). Both hold cameras by id; [`read_cameras`][pfields.interop.colmap_files.read_cameras]
and [`write_cameras`][pfields.interop.colmap_files.write_cameras] read and write them as
``{id: ColmapCamera}`` exactly (the text form writes each parameter as Python's shortest
exact decimal, so every float comes back bit for bit), and
[`load_colmap_camera`][pfields.interop.colmap_files.load_colmap_camera] gives the pfields camera
of one of them (or of a single line). Parameters convert with
[`pfields.interop.colmap`][pfields.interop.colmap].
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Mapping
from pathlib import Path

from .._checks import check_path
from .._files import write_bytes
from ..cameras import Camera, IntrinsicCamera
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from .colmap import COLMAP_MODELS, ColmapCamera, camera_from_colmap, camera_to_colmap

__all__ = [
    "COLMAP_MODEL_IDS",
    "MAX_CAMERAS_BYTES",
    "format_camera_line",
    "load_colmap_camera",
    "parse_camera_line",
    "read_cameras",
    "write_cameras",
]

#: COLMAP's model ids (``pycolmap.CameraModelId``), as ``cameras.bin`` stores them.
COLMAP_MODEL_IDS: dict[str, int] = {
    "SIMPLE_PINHOLE": 0,
    "PINHOLE": 1,
    "SIMPLE_RADIAL": 2,
    "RADIAL": 3,
    "OPENCV": 4,
    "OPENCV_FISHEYE": 5,
    "FULL_OPENCV": 6,
    "FOV": 7,
    "SIMPLE_RADIAL_FISHEYE": 8,
    "RADIAL_FISHEYE": 9,
    "THIN_PRISM_FISHEYE": 10,
    "RAD_TAN_THIN_PRISM_FISHEYE": 11,
    "SIMPLE_DIVISION": 12,
    "DIVISION": 13,
    "SIMPLE_FISHEYE": 14,
    "FISHEYE": 15,
    "EUCM": 16,
    "EQUIRECTANGULAR": 17,
}
_BY_ID = {i: name for name, i in COLMAP_MODEL_IDS.items()}

#: The largest camera file read (a reconstruction's cameras, not its images or points).
MAX_CAMERAS_BYTES = 1 << 26

_UINT32 = (1 << 32) - 1


def parse_camera_line(line: str) -> tuple[int, ColmapCamera]:
    """``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` → ``(id, ColmapCamera)``.

    The id may be left out (``MODEL WIDTH HEIGHT PARAMS...``: id 1).

    Raises
    ------
    InvalidInputError
        For a line that is not a camera of a COLMAP model with its number of parameters.
    """
    if not isinstance(line, str):
        raise InvalidTypeError(f"line must be a str; got {type(line).__name__}")
    fields = line.split()
    if fields and fields[0].isdigit():
        camera_id, fields = int(fields[0]), fields[1:]
    else:
        camera_id = 1
    if len(fields) < 3 or fields[0] not in COLMAP_MODELS:
        raise InvalidInputError(
            "a COLMAP camera line is 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...' with MODEL one "
            f"of {', '.join(COLMAP_MODELS)}; got {line.strip()[:80]!r}"
        )
    model, width, height, *params = fields
    names = COLMAP_MODELS[model]
    if len(params) != len(names):
        raise InvalidInputError(
            f"a {model} camera has {len(names)} parameters ({', '.join(names)}); got "
            f"{len(params)} in {line.strip()[:80]!r}"
        )
    try:
        w, h = int(width), int(height)
        values = tuple(float(p) for p in params)
    except ValueError:
        raise InvalidInputError(
            f"a COLMAP camera line has integer WIDTH, HEIGHT and numeric parameters; got "
            f"{line.strip()[:80]!r}"
        ) from None
    if not 0 <= camera_id <= _UINT32:
        raise InvalidInputError(f"CAMERA_ID must lie in [0, {_UINT32}]; got {camera_id}")
    return camera_id, ColmapCamera(model, w, h, values)


def format_camera_line(camera_id: int, camera: ColmapCamera | Camera) -> str:
    """The ``cameras.txt`` line of a camera (parameters as exact shortest decimals).

    Parameters
    ----------
    camera_id : int
        In ``[0, 2³²)``.
    camera : ColmapCamera or Camera
        A pfields camera converts with
        [`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap].

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For an id out of range or not an int, a camera that is neither, or parameters that
        are not finite.
    """
    camera_id, colmap = _checked(camera_id, camera)
    params = " ".join(_number(v) for v in colmap.params)
    return f"{camera_id} {colmap.model} {colmap.width} {colmap.height} {params}"


def _checked(camera_id: object, camera: object) -> tuple[int, ColmapCamera]:
    """A valid id and the COLMAP camera of ``camera``."""
    if isinstance(camera_id, bool) or not isinstance(camera_id, int):
        raise InvalidTypeError(f"camera ids must be int; got {camera_id!r}")
    if not 0 <= camera_id <= _UINT32:
        raise InvalidInputError(f"camera ids must lie in [0, {_UINT32}]; got {camera_id}")
    if isinstance(camera, ColmapCamera):
        colmap = camera
    elif isinstance(camera, Camera):
        colmap = camera_to_colmap(camera)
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
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in sizes):
        raise InvalidInputError(f"camera {camera_id}: width and height must be ints ≥ 0")
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in colmap.params):
        raise InvalidInputError(f"camera {camera_id}: parameters must be finite numbers")
    return camera_id, colmap


def _number(value: float) -> str:
    """Python's shortest exact decimal, without a trailing ``.0`` (COLMAP writes ``500``)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def read_cameras(path: str | os.PathLike[str]) -> dict[int, ColmapCamera]:
    """The cameras of a ``cameras.txt`` or ``cameras.bin`` file, by id (file order).

    The binary form is recognised by its content (its first 8 bytes are its count), so
    the file may have any name.

    Raises
    ------
    FileFormatError
        For a file that is neither, a truncated binary file, an unknown model, a repeated
        id, or a file larger than ``MAX_CAMERAS_BYTES``.
    """
    p = check_path("path", path)
    if p.stat().st_size > MAX_CAMERAS_BYTES:
        raise FileFormatError(f"{p}: larger than {MAX_CAMERAS_BYTES} bytes; not a camera file")
    data = p.read_bytes()
    try:
        if _looks_binary(data):
            return _from_binary(data)
        return _from_text(data.decode("utf-8"))
    except (PFieldsError, UnicodeDecodeError) as error:
        raise FileFormatError(f"{p}: not a COLMAP cameras file ({error})") from None


def _looks_binary(data: bytes) -> bool:
    if len(data) < 8:
        return False
    (count,) = struct.unpack("<Q", data[:8])
    return b"\0" in data[:8] and count * 24 <= len(data) - 8


def _from_text(text: str) -> dict[int, ColmapCamera]:
    cameras: dict[int, ColmapCamera] = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if not line.split()[0].isdigit():
            raise InvalidInputError(f"line {number} does not start with a CAMERA_ID")
        try:
            camera_id, camera = parse_camera_line(line)
        except InvalidInputError as error:
            raise InvalidInputError(f"line {number}: {error}") from None
        if camera_id in cameras:
            raise InvalidInputError(f"line {number}: camera {camera_id} again")
        cameras[camera_id] = camera
    return cameras


def _from_binary(data: bytes) -> dict[int, ColmapCamera]:
    (count,) = struct.unpack("<Q", data[:8])
    at = 8
    cameras: dict[int, ColmapCamera] = {}
    for _ in range(count):
        if at + 24 > len(data):
            raise InvalidInputError("truncated")
        camera_id, model_id, width, height = struct.unpack("<IiQQ", data[at : at + 24])
        at += 24
        model = _BY_ID.get(model_id)
        if model is None:
            raise InvalidInputError(f"camera {camera_id} has an unknown model id {model_id}")
        n = len(COLMAP_MODELS[model])
        if at + 8 * n > len(data):
            raise InvalidInputError("truncated")
        params = struct.unpack(f"<{n}d", data[at : at + 8 * n])
        at += 8 * n
        if camera_id in cameras:
            raise InvalidInputError(f"camera {camera_id} again")
        cameras[camera_id] = ColmapCamera(model, width, height, tuple(params))
    if at != len(data):
        raise InvalidInputError(f"{len(data) - at} bytes after the last camera")
    return cameras


def write_cameras(
    path: str | os.PathLike[str], cameras: Mapping[int, ColmapCamera | Camera]
) -> Path:
    """Write ``cameras.txt`` (any suffix but ``.bin``) or ``cameras.bin`` (``.bin``).

    Parameters
    ----------
    path : str or PathLike
        The file, written under a temporary name and renamed into place.
    cameras : Mapping[int, ColmapCamera or Camera]
        By id (``0 ≤ id < 2³²``); pfields cameras convert with
        [`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap] (roll and pitch are
        not part of a COLMAP camera).

    Returns
    -------
    Path
    """
    p = check_path("path", path)
    if not isinstance(cameras, Mapping):
        raise InvalidTypeError(f"cameras must map ids to cameras; got {type(cameras).__name__}")
    items = [_checked(camera_id, camera) for camera_id, camera in cameras.items()]
    if p.suffix.lower() == ".bin":
        chunks = [struct.pack("<Q", len(items))]
        for camera_id, c in items:
            chunks.append(struct.pack("<IiQQ", camera_id, COLMAP_MODEL_IDS[c.model], *c[1:3]))
            chunks.append(struct.pack(f"<{len(c.params)}d", *c.params))
        return write_bytes(p, b"".join(chunks))
    lines = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
        f"# Number of cameras: {len(items)}",
        *(format_camera_line(i, c) for i, c in items),
    ]
    return write_bytes(p, ("\n".join(lines) + "\n").encode("utf-8"))


def load_colmap_camera(
    source: str | os.PathLike[str],
    camera_id: int | None = None,
    *,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> IntrinsicCamera:
    """The pfields camera of a COLMAP camera line or of one camera of a cameras file.

    Parameters
    ----------
    source : str or PathLike
        A ``cameras.txt`` / ``cameras.bin`` file, or one line of ``cameras.txt`` (with or
        without its id).
    camera_id : int, optional
        Which camera of the file (needed when it holds several).
    roll, pitch : float, optional
        Radians (a COLMAP camera has no orientation to gravity).

    Raises
    ------
    InvalidInputError
        For a ``camera_id`` the file does not hold (the message lists its ids), or none
        given for a file of several cameras.
    FileFormatError
        For a file that is not a COLMAP cameras file.
    """
    if isinstance(source, str) and len(source.split()) >= 4 and not os.path.exists(source):
        line_id, camera = parse_camera_line(source)
        if camera_id is not None and camera_id != line_id:
            raise InvalidInputError(f"camera_id {camera_id}: the line is camera {line_id}")
        return camera_from_colmap(*camera, roll=roll, pitch=pitch)
    cameras = read_cameras(source)
    if camera_id is None:
        if len(cameras) != 1:
            raise InvalidInputError(
                f"{source} holds {len(cameras)} cameras: choose one by id ({_ids(cameras)})"
            )
        camera_id = next(iter(cameras))
    if camera_id not in cameras:
        raise InvalidInputError(f"{source} has no camera {camera_id}; its ids: {_ids(cameras)}")
    return camera_from_colmap(*cameras[camera_id], roll=roll, pitch=pitch)


def _ids(cameras: Mapping[int, ColmapCamera]) -> str:
    ids = list(cameras)
    shown = ", ".join(map(str, ids[:20]))
    return shown + (f", ... ({len(ids)} in all)" if len(ids) > 20 else "") if ids else "none"
