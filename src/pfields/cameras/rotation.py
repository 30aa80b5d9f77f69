"""Orientation to gravity: roll, pitch (and yaw for panoramas) as rotations.

World frame (used by panoramas): x right (east at yaw 0), y down (along gravity),
z forward. A camera with zero roll, pitch and yaw has its frame equal to the world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_angle, check_finite, points
from ..errors import InvalidInputError

__all__ = ["camera_from_world", "roll_pitch_from_up", "up_direction", "wrap_angle"]


#: Largest accepted ``|roll|`` in radians (rolls beyond ±π are allowed, e.g. after a flip).
ROLL_LIMIT = 2 * math.pi


def check_orientation(roll: Any, pitch: Any) -> tuple[float, float]:
    """Validate roll (``|roll| ≤ 2π``) and pitch (``|pitch| ≤ π/2``), radians."""
    r = check_angle("roll", roll, -ROLL_LIMIT, ROLL_LIMIT)
    p = check_angle("pitch", pitch, -math.pi / 2, math.pi / 2)
    return r, p


def wrap_angle(angle: float) -> float:
    """``angle`` brought into ``[-π, π]`` radians (``math.remainder`` by ``2π``).

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For an angle that is not a finite real number.
    """
    return math.remainder(check_finite("angle", angle), 2 * math.pi)


def up_direction(roll: float, pitch: float) -> NDArray[np.float64]:
    """World up in the camera frame.

    Parameters
    ----------
    roll, pitch : float
        Radians, in a camera's domain: ``|roll| ≤ 2π``, ``|pitch| ≤ π/2`` (the same check
        every camera makes); see [`pfields.conventions`][pfields.conventions].

    Returns
    -------
    a : ndarray, shape (3,)
        ``(-sin r · cos p, -cos r · cos p, sin p)``, a unit vector in camera axes
        (x right, y down, z forward).

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For angles that are not real numbers in those ranges.
    """
    roll, pitch = check_orientation(roll, pitch)
    cp = math.cos(pitch)
    return np.array([-math.sin(roll) * cp, -math.cos(roll) * cp, math.sin(pitch)])


def camera_from_world(roll: float, pitch: float, yaw: float = 0.0) -> NDArray[np.float64]:
    """Rotation matrix taking world directions to camera directions.

    Parameters
    ----------
    roll, pitch, yaw : float
        Radians, any finite angles. Yaw is the longitude of the optical axis, ``> 0``
        turns toward world +x.

    Returns
    -------
    R : ndarray, shape (3, 3)
        ``R @ d_world = d_camera``; ``R @ (0, -1, 0) == up_direction(roll, pitch)``.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For angles that are not finite real numbers.
    """
    roll, pitch = check_finite("roll", roll), check_finite("pitch", pitch)
    yaw = check_finite("yaw", yaw)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    r_roll = np.array([[cr, sr, 0.0], [-sr, cr, 0.0], [0.0, 0.0, 1.0]])
    r_pitch = np.array([[1.0, 0.0, 0.0], [0.0, cp, sp], [0.0, -sp, cp]])
    r_yaw = np.array([[cy, 0.0, -sy], [0.0, 1.0, 0.0], [sy, 0.0, cy]])
    out: NDArray[np.float64] = r_roll @ r_pitch @ r_yaw
    return out


def roll_pitch_from_up(up: ArrayLike) -> tuple[float, float]:
    """Roll and pitch (radians) of a camera whose world-up direction is ``up``.

    Parameters
    ----------
    up : array_like, shape (3,)
        World up in camera axes; finite, non-zero, need not be unit length.

    Returns
    -------
    roll, pitch : float
        Radians; roll in ``[-π, π]``, pitch in ``[-π/2, π/2]``. At pitch ±π/2 roll is
        undefined and returned as 0.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For anything but a finite, non-zero 3-vector.
    """
    a: NDArray[Any] = points("up", up, 3).astype(np.float64)
    if a.shape != (3,) or not np.isfinite(a).all() or not a.any():
        raise InvalidInputError(f"up must be a finite, non-zero 3-vector; got {a.tolist()}")
    x, y, z = (float(v) for v in a)
    horizontal = math.hypot(x, y)
    pitch = math.atan2(z, horizontal)
    roll = math.atan2(-x, -y) if horizontal > 0 else 0.0
    return roll, pitch
