"""Conversions between pfields and the tools people already use.

Each submodule converts one tool's camera parameters (and, where the tool has them, its
field arrays) to and from pfields cameras and :class:`~pfields.PerspectiveField`, with that
tool's units, pixel-centre convention and sign conventions checked against its source:

- :mod:`pfields.interop.perspective2d`: the official PerspectiveFields code (Jin et al.);
- :mod:`pfields.interop.geocalib`: GeoCalib (Veicht et al., ECCV 2024), pinhole only;
- :mod:`pfields.interop.py360convert`: ``py360convert.e2p`` arguments;
- :mod:`pfields.interop.opencv`: a 3×3 OpenCV intrinsic matrix ``K``.

None of them imports the tool it converts for.
"""

from __future__ import annotations

from . import geocalib, opencv, perspective2d, py360convert

__all__ = ["geocalib", "opencv", "perspective2d", "py360convert"]
