"""The domain of every parameter, as code: the limits pfields' validators enforce.

Each limit is derived in docs/reliability.md ("Domains and why"):

| limit | value | what it bounds |
|---|---|---|
| `MAX_SIZE` | 32766 | an image side in pixels (OpenCV's `remap` needs `< 32767`) |
| `MAX_PIXELS` | 2**28 | `width · height` (a float64 field of it is 6.7 GB) |
| `FOCAL_LIMIT` | 1e12 | a focal length in pixels (float32 squares stay `< 1e36`) |
| `EXTENT_LIMIT` | 1e6 | the principal point's distance to an image edge, in focal lengths |
| `PARAMETER_LIMIT` | 1e6 | a model's own parameter, where its declared domain is wider |
| `COORDINATE_LIMIT` | 1e12 | pixel positions `unproject` and `perspective_at` compute |
| `HOMOGRAPHY_CONDITION_LIMIT` | 1e8 | a homography's condition number in image units |
| `METADATA_MAX_CHARS` | 2**20 | a field file's JSON metadata, in characters |
| `METADATA_MAX_DEPTH` | 32 | the nesting of that JSON |
| `ARCHIVE_MAX_MEMBERS` | 64 | the members a field file's zip archive lists |
| `MAX_CAMERAS` | 2**20 | the cameras `sample_cameras` draws in one call |
| `MAX_WINDOWS` | 2**16 | the windows `sliding_window` runs its predictor on (the paper: 216) |
"""

from __future__ import annotations

__all__ = [
    "ARCHIVE_MAX_MEMBERS",
    "COORDINATE_LIMIT",
    "EXTENT_LIMIT",
    "FOCAL_LIMIT",
    "HOMOGRAPHY_CONDITION_LIMIT",
    "MAX_CAMERAS",
    "MAX_PIXELS",
    "MAX_SIZE",
    "MAX_WINDOWS",
    "METADATA_MAX_CHARS",
    "METADATA_MAX_DEPTH",
    "PARAMETER_LIMIT",
]

#: Largest image width or height in pixels (OpenCV's remap needs sides < 32767).
MAX_SIZE = 32766
#: Largest number of pixels ``width · height`` of a camera, a transform's output or a field
#: file.
MAX_PIXELS = 2**28
#: Largest focal length ``fx``, ``fy`` in pixels.
FOCAL_LIMIT = 1e12
#: Largest distance from the principal point to an image edge, in focal lengths.
EXTENT_LIMIT = 1e6
#: Largest magnitude of a camera model's own parameter (when its declared domain is wider).
PARAMETER_LIMIT = 1e6
#: Largest ``|x|``, ``|y|`` (pixels) that unprojection and ``perspective_at`` compute.
COORDINATE_LIMIT = 1e12
#: Largest condition number of a homography in image units.
HOMOGRAPHY_CONDITION_LIMIT = 1e8
#: Largest JSON metadata of a field file, in characters.
METADATA_MAX_CHARS = 2**20
#: Deepest nesting of a field file's JSON metadata (lists and objects).
METADATA_MAX_DEPTH = 32
#: Most members a field file's zip archive may list.
ARCHIVE_MAX_MEMBERS = 64
#: Most cameras ``sample_cameras`` draws in one call.
MAX_CAMERAS = 2**20
#: Most windows ``sliding_window`` runs its predictor on (rows · columns; the paper's 216).
MAX_WINDOWS = 2**16
