"""OpenCV's calibration files: ``cv2.FileStorage`` YAML and JSON with a camera.

OpenCV's calibration samples write the camera as ``image_width``, ``image_height``,
``camera_matrix`` (3×3) and ``distortion_coefficients`` (an ``opencv-matrix`` of 4, 5, 8,
12 or 14 values; ``cv2.fisheye``'s 4 with ``fisheye_model: 1``; none or an empty one: a
pinhole), among other keys that are read past.
[`read_opencv_camera`][pfields.interop.opencv_files.read_opencv_camera] and
[`write_opencv_camera`][pfields.interop.opencv_files.write_opencv_camera] read and write
these files without OpenCV, in either form (YAML: ``%YAML:1.0``; JSON: ``{...}``), with
every number exact (Python's shortest exact decimals; ``cv2.FileStorage`` reads them bit
for bit). Roll and pitch, which OpenCV's cameras lack, are written as ``pfields_roll`` and
``pfields_pitch`` (radians) and read back when present. The parameters convert with
[`pfields.interop.opencv`][pfields.interop.opencv] (``K``'s integer pixel centres).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from .._checks import check_path
from .._files import write_bytes
from ..cameras import Camera, IntrinsicCamera, check_camera
from ..errors import FileFormatError, InvalidInputError, PFieldsError
from .opencv import camera_from_opencv, opencv_from_camera

__all__ = ["MAX_OPENCV_BYTES", "opencv_camera_text", "read_opencv_camera", "write_opencv_camera"]

#: The largest OpenCV file read (calibration files may also hold every detected corner).
MAX_OPENCV_BYTES = 1 << 26

_KEYS = ("image_width", "image_height", "camera_matrix", "distortion_coefficients")
_ORIENTATION = ("pfields_roll", "pfields_pitch")


def read_opencv_camera(path: str | os.PathLike[str]) -> IntrinsicCamera:
    """The camera of an OpenCV FileStorage YAML or JSON calibration file.

    Returns
    -------
    IntrinsicCamera
        [`Pinhole`][pfields.Pinhole], [`BrownConrady`][pfields.BrownConrady] or (with
        ``fisheye_model`` non-zero) [`KannalaBrandt`][pfields.KannalaBrandt].

    Raises
    ------
    FileFormatError
        For a file that is neither form, lacks one of ``image_width``, ``image_height``,
        ``camera_matrix``, or whose values are not a camera (the reason is given).
    """
    p = check_path("path", path)
    if p.stat().st_size > MAX_OPENCV_BYTES:
        raise FileFormatError(f"{p}: larger than {MAX_OPENCV_BYTES} bytes; not a camera file")
    try:
        text = p.read_text(encoding="utf-8")
        values = _parse_json(text) if text.lstrip().startswith("{") else _parse_yaml(text)
        return _camera(values)
    except (PFieldsError, ValueError, RecursionError) as error:
        reason = " ".join(str(error).split()) or type(error).__name__
        raise FileFormatError(f"{p}: not an OpenCV camera file ({reason})") from None


def opencv_camera_text(camera: Camera, *, form: str = "yaml") -> str:
    """The text of an OpenCV FileStorage file (``form`` ``"yaml"`` or ``"json"``) of ``camera``.

    Raises
    ------
    InvalidTypeError
        For a model OpenCV has none of (see
        [`opencv_from_camera`][pfields.interop.opencv.opencv_from_camera]).
    InvalidInputError
        For another ``form``.
    """
    cam = check_camera(camera)
    k, dist, fisheye = opencv_from_camera(cam)
    if form not in ("yaml", "json"):
        raise InvalidInputError(f"form must be 'yaml' or 'json'; got {form!r}")
    scalars: dict[str, Any] = {"image_width": cam.width, "image_height": cam.height}
    if fisheye:
        scalars["fisheye_model"] = 1
    matrices = {"camera_matrix": k}
    if dist.size:  # a pinhole has none (OpenCV reads an empty matrix as no matrix)
        matrices["distortion_coefficients"] = dist.reshape(-1, 1)
    orientation = {"pfields_roll": cam.roll, "pfields_pitch": cam.pitch}
    if form == "json":
        data: dict[str, Any] = dict(scalars)
        for name, m in matrices.items():
            data[name] = {
                "type_id": "opencv-matrix",
                "rows": m.shape[0],
                "cols": m.shape[1],
                "dt": "d",
                "data": [float(v) for v in m.reshape(-1)],
            }
        data |= {n: float(v) for n, v in orientation.items()}
        return json.dumps(data, indent=4) + "\n"
    lines = ["%YAML:1.0", "---"]
    lines += [f"{n}: {v}" for n, v in scalars.items()]
    for name, m in matrices.items():
        lines += [
            f"{name}: !!opencv-matrix",
            f"   rows: {m.shape[0]}",
            f"   cols: {m.shape[1]}",
            "   dt: d",
            f"   data: [ {', '.join(_number(v) for v in m.reshape(-1))} ]",
        ]
    lines += [f"{n}: {_number(v)}" for n, v in orientation.items()]
    return "\n".join(lines) + "\n"


def write_opencv_camera(path: str | os.PathLike[str], camera: Camera) -> Path:
    """Write ``camera`` as an OpenCV FileStorage file: JSON for ``.json``, else YAML."""
    p = check_path("path", path)
    form = "json" if p.suffix.lower() == ".json" else "yaml"
    return write_bytes(p, opencv_camera_text(camera, form=form).encode("utf-8"))


def _number(value: float) -> str:
    """Shortest exact decimal that FileStorage reads as a real (``1.`` style not needed)."""
    v = float(value)
    if not math.isfinite(v):
        raise InvalidInputError(f"camera values must be finite; got {v}")
    return repr(v)


def _camera(values: dict[str, Any]) -> IntrinsicCamera:
    missing = [k for k in _KEYS[:3] if k not in values]
    if missing:
        raise InvalidInputError(f"no {', '.join(missing)}")
    width, height = values["image_width"], values["image_height"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (width, height)):
        raise InvalidInputError("image_width and image_height must be integers")
    k = _matrix(values["camera_matrix"], "camera_matrix")
    dist = values.get("distortion_coefficients")
    d = None if dist is None else _matrix(dist, "distortion_coefficients").reshape(-1)
    orientation = [values.get(n, 0.0) for n in _ORIENTATION]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in orientation):
        raise InvalidInputError("pfields_roll and pfields_pitch must be numbers")
    fisheye = values.get("fisheye_model", 0)
    return camera_from_opencv(
        k,
        d,
        width,
        height,
        fisheye=bool(fisheye),
        roll=float(orientation[0]),
        pitch=float(orientation[1]),
    )


def _matrix(value: Any, name: str) -> np.ndarray[Any, np.dtype[np.float64]]:
    if not isinstance(value, dict) or value.get("type_id", "opencv-matrix") != "opencv-matrix":
        raise InvalidInputError(f"{name} is not an opencv-matrix")
    rows, cols, data = value.get("rows"), value.get("cols"), value.get("data")
    if not (isinstance(rows, int) and isinstance(cols, int) and isinstance(data, list)):
        raise InvalidInputError(f"{name} lacks rows, cols or data")
    if rows * cols != len(data) or not all(isinstance(v, int | float) for v in data):
        raise InvalidInputError(f"{name}: {rows}×{cols} needs {rows * cols} numbers")
    return np.array(data, dtype=np.float64).reshape(rows, cols)


# -- the two forms --------------------------------------------------------------------------


def _parse_json(text: str) -> dict[str, Any]:
    data = json.loads(text)
    if not isinstance(data, dict):
        raise InvalidInputError("the JSON is not an object")
    return data


_KEY = re.compile(r"^([A-Za-z_][\w-]*)\s*:\s*(.*?)\s*$")


def _parse_yaml(text: str) -> dict[str, Any]:
    """The top-level scalars and ``opencv-matrix`` mappings of FileStorage's YAML.

    Other nested values (sequences, other mappings) are read past.
    """
    lines = text.splitlines()
    if not lines or not lines[0].startswith("%YAML"):
        raise InvalidInputError("neither JSON nor FileStorage YAML (no %YAML header)")
    values: dict[str, Any] = {}
    i = 1
    while i < len(lines):
        line = lines[i]
        i += 1
        if not line.strip() or line.startswith(("---", "#", "...")) or line[0].isspace():
            continue
        match = _KEY.match(line)
        if match is None:
            continue
        key, rest = match.groups()
        block: list[str] = []
        while i < len(lines) and (not lines[i].strip() or lines[i][0].isspace()):
            block.append(lines[i])
            i += 1
        if rest.startswith("!!opencv-matrix") or (not rest and _is_matrix(block)):
            values[key] = _yaml_matrix(block)
        elif rest:
            values[key] = _scalar(rest)
    return values


def _is_matrix(block: list[str]) -> bool:
    keys = {m.group(1) for line in block if (m := _KEY.match(line.strip()))}
    return {"rows", "cols", "data"} <= keys


def _yaml_matrix(block: list[str]) -> dict[str, Any]:
    text = "\n".join(line.strip() for line in block)
    out: dict[str, Any] = {}
    for key in ("rows", "cols", "dt"):
        found = re.search(rf"^{key}\s*:\s*(\S+)", text, re.M)
        if found:
            out[key] = _scalar(found.group(1))
    data = re.search(r"^data\s*:\s*\[(.*?)\]", text, re.M | re.S)
    if data is None:
        raise InvalidInputError("an opencv-matrix without data: [...]")
    items = [v for v in data.group(1).replace("\n", " ").split(",") if v.strip()]
    out["data"] = [_scalar(v.strip()) for v in items]
    return out


def _scalar(text: str) -> Any:
    """An int, a float (``1.``, ``.5``, ``1e-3``, ``.Inf``, ``.NaN``) or a string."""
    if text.startswith('"') and text.endswith('"') and len(text) >= 2:
        return text[1:-1]
    if re.fullmatch(r"[-+]?\d+", text):
        return int(text)
    special = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}
    if text.lower() in special:
        return special[text.lower()]
    try:
        return float(text)
    except ValueError:
        return text
