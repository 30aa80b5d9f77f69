"""The domain of every parameter, as code: the limits pfields' validators enforce.

Each limit is derived in ``docs/reliability.md`` (section "Domains"); in short:

==============================  ===========================================================
``MAX_SIZE = 32766``            largest image side in pixels: OpenCV's ``remap`` (rendering)
                                needs sides ``< SHRT_MAX = 32767``.
``MAX_PIXELS = 2**28``          largest ``width · height``: a float64 field of that size is
                                6.7 GB (25 bytes a pixel), a float32 one 4.6 GB.
``FOCAL_LIMIT = 1e12``          largest focal length in pixels (with ``EXTENT_LIMIT`` it keeps
                                every float32 square of a field kernel below ``1e36``; float32
                                overflows at ``3.4e38``).
``EXTENT_LIMIT = 1e6``          largest distance, in focal lengths, from the principal point
                                to an image edge: ``|x − cx| ≤ 1e6·fx`` on ``[0, W]`` (and in
                                y). Normalised coordinates stay ``≤ 1e6``, their squares
                                ``≤ 1e12``: exact to ``2.2e-10`` relative in float64 and far
                                from float32's range; an equirectangular longitude of ``1e6``
                                rad is still exact to ``2.2e-10`` rad.
``PARAMETER_LIMIT = 1e6``       largest ``|value|`` of a model's own parameter (``xi``, …)
                                when its declared domain is wider.
``COORDINATE_LIMIT = 1e12``     largest ``|x|``, ``|y|`` of a pixel position that
                                ``unproject`` and ``perspective_at`` compute (beyond it the
                                point is invalid, not an error).
``HOMOGRAPHY_CONDITION_LIMIT``  ``1e8``: the largest condition number of a homography in
                                image units (pixel coordinates divided by the image's longer
                                side); its inverse is then exact to ``2.2e-8`` relative.
``METADATA_MAX_CHARS``          ``2**20``: the largest JSON metadata of a field file.
``METADATA_MAX_DEPTH = 32``     the deepest nesting of that JSON.
``ARCHIVE_MAX_MEMBERS = 64``    the most members a field file's zip archive may list.
``MAX_CAMERAS = 2**20``         the most cameras ``sample_cameras`` draws in one call (a list
                                of Python objects, about 1 KB each).
==============================  ===========================================================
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
