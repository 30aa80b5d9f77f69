"""Orientation to gravity: roll, pitch (and yaw for panoramas) as rotations.

World frame (used by panoramas): x right (east at yaw 0), y down (along gravity),
z forward. A camera with zero roll, pitch and yaw has its frame equal to the world frame.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._backend import is_array, namespace
from .._checks import check_angle, check_finite, points
from ..errors import InvalidInputError

__all__ = [
    "camera_from_world",
    "check_orientation",
    "check_pitch",
    "check_roll",
    "roll_pitch_from_up",
    "up_direction",
    "wrap_angle",
]


#: Largest accepted ``|roll|`` in radians (rolls beyond ±π are allowed, e.g. after a flip).
ROLL_LIMIT = 2 * math.pi
#: Angles up to this size (radians) are wrapped by ``math.remainder`` (exact); larger ones
#: by ``atan2(sin θ, cos θ)`` (``wrap_angle``).
WRAP_EXACT_BELOW = 1e6


def wrap_angle(angle: Any) -> Any:
    """``angle`` brought into ``[-π, π]`` radians: the angle of ``(cos θ, sin θ)``.

    Every finite angle wraps to the direction its cosine and sine give (the rotation a
    matrix built from them applies). Up to ``|θ| ≤ WRAP_EXACT_BELOW`` (``1e6`` rad) this is
    ``math.remainder(θ, 2π)``, exact in floating point and within ``|θ| · 4e-17`` rad
    (``4e-11`` at the bound) of the true reduction; beyond it, where that remainder by the
    rounded ``2π`` drifts by whole radians, it is ``atan2(sin θ, cos θ)`` (whose argument
    reduction is exact), within one rounding of the true value.

    Parameters
    ----------
    angle : float or array
        Radians: a number, or an array of any array-API library (element by element,
        differentiable: the derivative is 1).

    Returns
    -------
    float or array
        A Python float for a number, an array of the same namespace otherwise.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For a number that is not a finite real number (arrays are wrapped as they are).
    """
    if is_array(angle):
        xp = namespace(angle)
        turns = xp.round(angle * (1.0 / (2 * math.pi)))
        near = xp.abs(angle) <= WRAP_EXACT_BELOW
        reduced = angle - turns * (2 * math.pi)
        far = xp.atan2(xp.sin(angle), xp.cos(angle))
        return xp.where(near, reduced, far)
    x = check_finite("angle", angle)
    if abs(x) <= WRAP_EXACT_BELOW:
        return math.remainder(x, 2 * math.pi)
    return math.atan2(math.sin(x), math.cos(x))


def check_roll(name: str, value: Any) -> float:
    """A roll in the cameras' domain, ``|roll| ≤ ROLL_LIMIT`` (2π) radians, as a float."""
    return check_angle(name, value, -ROLL_LIMIT, ROLL_LIMIT)


def check_pitch(name: str, value: Any) -> float:
    """A pitch in the cameras' domain, ``|pitch| ≤ π/2`` radians, as a float."""
    return check_angle(name, value, -math.pi / 2, math.pi / 2)


def check_orientation(roll: Any, pitch: Any) -> tuple[float, float]:
    """``(roll, pitch)`` checked as every camera checks them (radians)."""
    return check_roll("roll", roll), check_pitch("pitch", pitch)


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
