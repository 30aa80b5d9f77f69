"""Conversions between pfields and the tools people already use.

Each submodule converts one tool's camera parameters (and, where the tool has them, its
field arrays) to and from pfields cameras and [`PerspectiveField`][pfields.PerspectiveField], with
that
tool's units, pixel-centre convention and sign conventions checked against its source:

- [`pfields.interop.perspective2d`][pfields.interop.perspective2d]: the official PerspectiveFields
  code (Jin et al.);
- [`pfields.interop.geocalib`][pfields.interop.geocalib]: GeoCalib (Veicht et al., ECCV 2024),
  pinhole only;
- [`pfields.interop.py360convert`][pfields.interop.py360convert]: ``py360convert.e2p`` arguments;
- [`pfields.interop.opencv`][pfields.interop.opencv]: a 3×3 OpenCV intrinsic matrix ``K``.

None of them imports the tool it converts for.
"""

from __future__ import annotations

from . import geocalib, opencv, perspective2d, py360convert

__all__ = ["geocalib", "opencv", "perspective2d", "py360convert"]
