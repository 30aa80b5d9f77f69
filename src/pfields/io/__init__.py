"""Files: Perspective Fields as ``.npz`` with JSON metadata, and images.

A field file ([`fields`][pfields.fields]) holds the arrays ``up (H, W, 2)``,
``latitude (H, W)``, ``valid (H, W)`` and ``metadata``, a JSON string with the conventions
id, the units, the pfields version and, when known, the camera
([`pfields.cameras.dict_from_camera`][pfields.cameras.dict_from_camera]). Loading checks all of it;
nothing is silently
reinterpreted. Images (``images``) are read and written in RGB(A) order.
"""

from __future__ import annotations

from .fields import load_camera, load_field, load_metadata, save_field
from .images import read_image, write_image

__all__ = ["load_camera", "load_field", "load_metadata", "read_image", "save_field", "write_image"]
