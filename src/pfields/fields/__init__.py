"""Perspective Fields: the per-pixel Up vector and Latitude of a camera.

For a pixel with unit viewing ray ``r`` and world up ``a`` (camera frame):

- Latitude ``φ = atan2(r·a, ‖r × a‖)``, the angle between the ray and the horizon.
- Up vector: the unit image direction in which a point moves when it moves up in the
  world, ``u ∝ d/dc P(r + c·t)`` with ``t = a − (a·r) r`` (paper Eq. 1).

Two routes compute it: the closed form (the analytic derivative of each model's
projection; for the pinhole, a separable formula) and finite differences of the
projection, which works for any model and checks the closed forms in the tests.
"""

from ..conventions import ZENITH_TOLERANCE
from ._compute import FINITE_DIFFERENCE_STEP, perspective_at, perspective_field
from ._field import PerspectiveField, check_field

__all__ = [
    "FINITE_DIFFERENCE_STEP",
    "ZENITH_TOLERANCE",
    "PerspectiveField",
    "check_field",
    "perspective_at",
    "perspective_field",
]
