"""GeoCalib (``cvg/GeoCalib``) camera vectors and gravity ↔ pfields, pinhole only.

Conventions of GeoCalib (read from ``geocalib/camera.py`` and ``geocalib/gravity.py``):

- a camera is the vector ``[w, h, fx, fy, cx, cy, k1, k2]`` in pixels; its pixel grid is
  ``arange(0, w)``, i.e. **integer pixel centres**, so ``cx_pfields = cx + 0.5``;
- ``k1, k2`` are the distortion of its ``simple_radial``/``simple_divisional`` models. This
  module converts the pinhole only (``k1 = k2 = 0``) and refuses anything else: pfields has
  no radial-distortion model yet;
- its ``Gravity`` is a unit vector in the camera frame (x right, y down, z forward) that,
  despite the name, points **up**: ``Gravity.from_rp(roll, pitch) =
  (−sin r·cos p, −cos r·cos p, sin p)`` and latitudes are ``asin(ray · vec3d)``. This is
  pfields' world-up direction with the same roll and pitch (radians) and the same signs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, check_finite
from ..cameras import Pinhole, roll_pitch_from_up, up_direction
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "camera_from_vector",
    "gravity_from_roll_pitch",
    "roll_pitch_from_gravity",
    "vector_from_camera",
]

#: GeoCalib's pixel centres are integers: pfields coordinate minus GeoCalib coordinate.
GEOCALIB_OFFSET = OPENCV_OFFSET


def camera_from_vector(vector: ArrayLike, *, roll: float = 0.0, pitch: float = 0.0) -> Pinhole:
    """A pfields pinhole from a GeoCalib camera vector.

    Parameters
    ----------
    vector : array_like, shape (6,) or (8,)
        ``[w, h, fx, fy, cx, cy]`` or ``[w, h, fx, fy, cx, cy, k1, k2]`` as in GeoCalib's
        ``Camera._data`` (e.g. ``result["camera"]._data[0].cpu().numpy()``); integer pixel
        centres. ``k1`` and ``k2`` must be zero (pinhole only).
    roll, pitch : float, optional
        Radians, as GeoCalib's ``Gravity.rp`` (same signs as pfields').

    Returns
    -------
    Pinhole
        ``cx + 0.5``, ``cy + 0.5``; the same focal lengths, roll and pitch.

    Raises
    ------
    InvalidInputError
        For a wrong length, a non-integer size or non-zero distortion.

    Examples
    --------
    >>> from pfields.interop import geocalib
    >>> cam = geocalib.camera_from_vector([640, 480, 500, 500, 319.5, 239.5, 0, 0], pitch=0.1)
    >>> cam.cx, cam.cy, cam.pitch
    (320.0, 240.0, 0.1)
    """
    v = np.asarray(as_float_array("vector", vector), dtype=np.float64)
    if v.shape not in ((6,), (8,)):
        raise InvalidInputError(
            f"vector must have shape (6,) or (8,): [w, h, fx, fy, cx, cy(, k1, k2)]; got {v.shape}"
        )
    if not np.isfinite(v).all():
        raise InvalidInputError(f"vector must be finite; got {v.tolist()}")
    if v.shape == (8,) and (v[6] != 0 or v[7] != 0):
        raise InvalidInputError(
            f"only GeoCalib's pinhole converts (k1 = k2 = 0); got k1 = {v[6]:g}, k2 = {v[7]:g}"
            " — pfields has no radial distortion model yet"
        )
    w, h = float(v[0]), float(v[1])
    if not (w.is_integer() and h.is_integer()):
        raise InvalidInputError(f"vector's width and height must be whole pixels; got {w}, {h}")
    return Pinhole(
        int(w),
        int(h),
        float(v[2]),
        float(v[3]),
        float(v[4]) + GEOCALIB_OFFSET,
        float(v[5]) + GEOCALIB_OFFSET,
        roll=check_finite("roll", roll),
        pitch=check_finite("pitch", pitch),
    )


def vector_from_camera(camera: Pinhole) -> NDArray[np.float64]:
    """The GeoCalib camera vector of a pfields pinhole.

    Parameters
    ----------
    camera : Pinhole

    Returns
    -------
    vector : ndarray, shape (8,)
        ``[w, h, fx, fy, cx − 0.5, cy − 0.5, 0, 0]`` (float64). Roll and pitch are not
        part of it: use
        [`gravity_from_roll_pitch`][pfields.interop.geocalib.gravity_from_roll_pitch] or
        ``camera.roll``/``camera.pitch``.
    """
    if not isinstance(camera, Pinhole):
        raise InvalidTypeError(
            f"camera must be a Pinhole (only GeoCalib's pinhole converts); got "
            f"{type(camera).__name__}"
        )
    c = camera
    return np.array(
        [
            float(c.width),
            float(c.height),
            c.fx,
            c.fy,
            c.cx - GEOCALIB_OFFSET,
            c.cy - GEOCALIB_OFFSET,
            0.0,
            0.0,
        ]
    )


def gravity_from_roll_pitch(roll: float, pitch: float) -> NDArray[np.float64]:
    """GeoCalib's ``Gravity.from_rp(roll, pitch).vec3d``.

    Parameters
    ----------
    roll, pitch : float
        Radians.

    Returns
    -------
    vec3d : ndarray, shape (3,)
        ``(−sin r·cos p, −cos r·cos p, sin p)``: the world-up direction in the camera frame,
        identical to [`pfields.up_direction`][pfields.up_direction].
    """
    r = check_finite("roll", roll)
    p = check_finite("pitch", pitch)
    return up_direction(r, p)


def roll_pitch_from_gravity(vec3d: ArrayLike) -> tuple[float, float]:
    """Roll and pitch (radians) of a GeoCalib gravity vector (its ``Gravity.rp``).

    Parameters
    ----------
    vec3d : array_like, shape (3,)
        GeoCalib's ``Gravity.vec3d`` (need not be unit length).

    Returns
    -------
    roll, pitch : float
        Radians; roll in ``(−π, π]``, pitch ``asin(z)`` in ``[−π/2, π/2]``. GeoCalib computes
        the roll with an ``asin`` and a branch; this is the same angle from ``atan2``.
    """
    g = np.asarray(as_float_array("vec3d", vec3d), dtype=np.float64)
    if g.shape != (3,) or not np.isfinite(g).all() or not np.any(g):
        raise InvalidInputError(f"vec3d must be a finite non-zero 3-vector; got {g.tolist()}")
    roll, pitch = roll_pitch_from_up(g / np.abs(g).max())  # its direction, without overflow
    return roll, pitch
