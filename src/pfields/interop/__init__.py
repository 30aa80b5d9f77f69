"""Conversions between pfields and the tools people already use.

Each submodule converts one tool's camera parameters (and, where the tool has them, its
field arrays) to and from pfields cameras and [`PerspectiveField`][pfields.PerspectiveField], with
that
tool's units, pixel-centre convention and sign conventions checked against its source:

- [`pfields.interop.perspective2d`][pfields.interop.perspective2d]: the official PerspectiveFields
  code (Jin et al.);
- [`pfields.interop.colmap`][pfields.interop.colmap]: every COLMAP camera model
  (``cameras.txt``, ``pycolmap.Camera``);
- [`pfields.interop.geocalib`][pfields.interop.geocalib]: GeoCalib (Veicht et al., ECCV 2024):
  its pinhole, simple radial, radial and simple divisional cameras, one vector or batched
  camera and gravity tensors;
- [`pfields.interop.kornia`][pfields.interop.kornia]: kornia's ``PinholeCamera`` (its
  intrinsics, extrinsics and image size tensors) ↔ a pinhole batch;
- [`pfields.interop.py360convert`][pfields.interop.py360convert]: ``py360convert.e2p`` arguments;
- [`pfields.interop.opencv`][pfields.interop.opencv]: OpenCV's ``K`` with ``distCoeffs`` or
  ``cv2.fisheye``'s ``D``;
- [`pfields.interop.colmap_files`][pfields.interop.colmap_files]: COLMAP's ``cameras.txt``,
  ``cameras.bin`` and camera lines; [`pfields.interop.opencv_files`][pfields.interop.opencv_files]:
  OpenCV's FileStorage calibration files (YAML, JSON), read and written without OpenCV;
- [`pfields.interop.names`][pfields.interop.names]: the COLMAP, OpenCV, GeoCalib and kornia
  names of every model, for [`pfields.cameras.describe`][pfields.cameras.description.describe];
- [`pfields.interop.files`][pfields.interop.files]: field files as the ecosystem writes them
  (plain ``np.savez``, the official network's output keys, ``torch.save`` dicts) and camera
  JSON files: [`load_any_field`][pfields.interop.files.load_any_field],
  [`load_any_camera`][pfields.interop.files.load_any_camera].

None of them imports the tool it converts for (``files`` imports PyTorch only to read a
``torch.save`` file; ``kornia.to_kornia`` imports kornia to build its camera).
"""

from __future__ import annotations

from . import (
    colmap,
    colmap_files,
    files,
    geocalib,
    kornia,
    names,
    opencv,
    opencv_files,
    perspective2d,
    py360convert,
)
from .files import load_any_camera, load_any_field

__all__ = [
    "colmap",
    "colmap_files",
    "files",
    "geocalib",
    "kornia",
    "load_any_camera",
    "load_any_field",
    "names",
    "opencv",
    "opencv_files",
    "perspective2d",
    "py360convert",
]
