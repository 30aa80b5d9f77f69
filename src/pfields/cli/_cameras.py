"""Cameras on the command line in the ecosystem's forms: pfields JSON, COLMAP, OpenCV.

``--camera`` takes a pfields camera JSON or field file, a COLMAP ``cameras.txt`` /
``cameras.bin`` (``--camera-id`` chooses one of several), one line of ``cameras.txt``
(quoted: ``'1 OPENCV 1920 1080 fx fy cx cy k1 k2 p1 p2'``), or an OpenCV FileStorage YAML or
JSON calibration file. Cameras are written in each form by
[`camera_text`][pfields.cli._cameras.camera_text] and
[`write_cameras`][pfields.cli._cameras.write_cameras].
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "CAMERA_FORMATS",
    "camera_format_of",
    "camera_text",
    "read_camera",
    "write_cameras",
]

#: The forms a camera is written in: ``--camera-format``.
CAMERA_FORMATS = ("json", "colmap", "opencv")

_COLMAP_SUFFIXES = (".txt", ".bin")
_OPENCV_SUFFIXES = (".yml", ".yaml")

CAMERA_HELP = (
    "the camera: pfields camera JSON or a field file storing it, COLMAP cameras.txt or "
    "cameras.bin (with --camera-id), a quoted cameras.txt line ('1 OPENCV 1920 1080 fx fy cx "
    "cy k1 k2 p1 p2'), or an OpenCV FileStorage .yml/.json (camera_matrix, "
    "distortion_coefficients, image_width, image_height)"
)


def read_camera(spec: str, camera_id: int | None = None) -> Any:
    """The camera a ``--camera`` value names (see the module's description).

    Raises
    ------
    InvalidInputError
        For ``camera_id`` with a form that holds one camera, or one the file lacks.
    FileFormatError
        For a file that is none of the forms.
    """
    from ..errors import InvalidInputError
    from ..interop.colmap_files import load_colmap_camera
    from ..interop.files import load_any_camera
    from ..interop.opencv_files import read_opencv_camera

    path = Path(spec)
    if not path.exists() and len(spec.split()) >= 4:  # a line of cameras.txt
        return load_colmap_camera(spec, camera_id)
    kind = _kind(path)
    if kind == "colmap":
        return load_colmap_camera(path, camera_id)
    if camera_id is not None:
        raise InvalidInputError(
            f"--camera-id chooses a camera of a COLMAP cameras file; {spec} holds one camera"
        )
    if kind == "opencv":
        return read_opencv_camera(path)
    return load_any_camera(path)


def _kind(path: Path) -> str:
    """``"colmap"``, ``"opencv"`` or ``"pfields"`` (JSON or field file) by suffix and content."""
    suffix = path.suffix.lower()
    if suffix in _COLMAP_SUFFIXES:
        return "colmap"
    if suffix in _OPENCV_SUFFIXES:
        return "opencv"
    if not path.is_file():
        return "pfields"  # which says what is wrong with it
    with path.open("rb") as handle:
        head = handle.read(4096)
    if head.startswith(b"%YAML"):
        return "opencv"
    if head.lstrip().startswith(b"{") and b'"camera_matrix"' in _json_keys(path, head):
        return "opencv"
    return "pfields"


def _json_keys(path: Path, head: bytes) -> bytes:
    """The top-level keys of a small JSON file (as JSON text), or ``head`` for a large one."""
    if path.stat().st_size > 1 << 20:
        return head
    try:
        data = json.loads(path.read_bytes())
    except (ValueError, RecursionError):
        return b""
    return json.dumps(list(data) if isinstance(data, dict) else []).encode()


def camera_format_of(path: str | os.PathLike[str], given: str | None) -> str:
    """The form of a camera file to write: ``given``, or by its suffix.

    ``.txt``, ``.bin``: COLMAP; ``.yml``, ``.yaml``: OpenCV; else pfields JSON.
    """
    if given is not None:
        return given
    suffix = Path(path).suffix.lower()
    if suffix in _COLMAP_SUFFIXES:
        return "colmap"
    return "opencv" if suffix in _OPENCV_SUFFIXES else "json"


def camera_text(cameras: Sequence[tuple[str, Any]], form: str) -> str:
    """The text of named cameras in ``form``: pfields JSON Lines, ``cameras.txt``, OpenCV YAML.

    COLMAP's cameras get ids 1, 2, ... in order, each after a comment naming its source and
    the roll and pitch a COLMAP camera does not hold; OpenCV's form holds one camera.
    """
    from ..cameras import dict_from_camera
    from ..errors import InvalidInputError
    from ..interop.colmap import camera_to_colmap
    from ..interop.colmap_files import format_camera_line
    from ..interop.opencv_files import opencv_camera_text

    if form == "json":
        return "".join(json.dumps(dict_from_camera(c)) + "\n" for _, c in cameras)
    if form == "colmap":
        lines = ["# Camera list with one line of data per camera:"]
        lines.append("#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]")
        for camera_id, (name, camera) in enumerate(cameras, 1):
            lines.append(
                f"# {name}: roll {camera.roll!r}, pitch {camera.pitch!r} rad "
                f"({math.degrees(camera.roll):.4g}°, {math.degrees(camera.pitch):.4g}°)"
            )
            lines.append(format_camera_line(camera_id, camera_to_colmap(camera)))
        return "\n".join(lines) + "\n"
    if form == "opencv":
        if len(cameras) != 1:
            raise InvalidInputError(
                f"an OpenCV camera file holds one camera; got {len(cameras)} (use "
                "--camera-format colmap or json for several)"
            )
        return opencv_camera_text(cameras[0][1])
    known = ", ".join(CAMERA_FORMATS)
    raise InvalidInputError(f"camera format must be one of {known}; got {form!r}")


def write_cameras(path: str, cameras: Sequence[tuple[str, Any]], form: str) -> Path:
    """Write named cameras to ``path`` in ``form`` (``cameras.bin`` for COLMAP ``.bin``).

    A JSON or OpenCV file holds one camera; COLMAP's hold them all, with ids 1, 2, ...
    (OpenCV's form is JSON FileStorage for ``.json``, else YAML.)
    """
    from .._files import write_bytes
    from ..errors import InvalidInputError
    from ..interop.colmap_files import write_cameras as write_colmap
    from ..interop.opencv_files import opencv_camera_text

    target = Path(path)
    if form == "colmap" and target.suffix.lower() == ".bin":
        return write_colmap(target, {i: c for i, (_, c) in enumerate(cameras, 1)})
    if form in ("json", "opencv") and len(cameras) != 1:
        raise InvalidInputError(
            f"a {form} camera file holds one camera; got {len(cameras)} (use --camera-format "
            "colmap for several)"
        )
    if form == "opencv":
        kind = "json" if target.suffix.lower() == ".json" else "yaml"
        text = opencv_camera_text(cameras[0][1], form=kind)
    elif form == "json":
        from ..cameras import dict_from_camera

        text = json.dumps(dict_from_camera(cameras[0][1]), indent=2) + "\n"
    else:
        text = camera_text(cameras, form)
    return write_bytes(target, text.encode("utf-8"))
