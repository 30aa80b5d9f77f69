"""Errors of a predicted camera: roll, pitch, FoV* and principal point."""

from __future__ import annotations

import dataclasses
import math

from ..cameras import Camera, check_camera, general_vfov, principal_point
from ..errors import InvalidInputError

__all__ = ["CameraErrors", "camera_errors"]


@dataclasses.dataclass(frozen=True)
class CameraErrors:
    """Absolute errors of a predicted camera (see ``camera_errors``).

    Attributes
    ----------
    roll_deg, pitch_deg : float
        ``|Δroll|`` and ``|Δpitch|`` on the circle, degrees in ``[0, 180]``.
    general_vfov_deg : float
        ``|ΔFoV*|`` ([`general_vfov`][pfields.metrics.cameras.general_vfov]), degrees.
    rel_cx, rel_cy : float
        ``|Δ(cx / W)|`` and ``|Δ(cy / H)|``: principal point error relative to the image
        width and height.
    """

    roll_deg: float
    pitch_deg: float
    general_vfov_deg: float
    rel_cx: float
    rel_cy: float

    def as_dict(self) -> dict[str, float]:
        """Every attribute as a plain Python float."""
        return dataclasses.asdict(self)


def _principal_point(camera: Camera, name: str) -> tuple[float, float]:
    try:
        return principal_point(camera)
    except InvalidInputError as error:
        raise InvalidInputError(f"{name}: {error}") from error


def _circle(d: float) -> float:
    return abs(math.atan2(math.sin(d), math.cos(d)))


def camera_errors(pred: Camera, gt: Camera) -> CameraErrors:
    """Errors of a predicted camera: roll, pitch, general vfov and principal point.

    Parameters
    ----------
    pred, gt : Camera
        Any pfields cameras (they may differ in model and size).

    Returns
    -------
    CameraErrors
        Angles in degrees, principal point relative to each camera's own width and
        height.

    Raises
    ------
    InvalidInputError
        When [`general_vfov`][pfields.metrics.cameras.general_vfov] or the principal point is
        undefined for a camera.

    Notes
    -----
    The principal point of any model is the image of the optical axis, the projection
    of the ray ``(0, 0, 1)`` (for [`Warped`][pfields.Warped], the homography applied to the
    base camera's principal point). Roll is meaningless at pitch ±90°; its error is
    reported as computed. The official ``ParamEvaluator`` takes ``|Δroll|`` without
    wrapping; the two agree whenever the raw difference is below 180°.
    """
    p = check_camera(pred, "pred")
    g = check_camera(gt, "gt")
    pcx, pcy = _principal_point(p, "pred")
    gcx, gcy = _principal_point(g, "gt")
    return CameraErrors(
        roll_deg=math.degrees(_circle(p.roll - g.roll)),
        pitch_deg=math.degrees(_circle(p.pitch - g.pitch)),
        general_vfov_deg=math.degrees(abs(general_vfov(p) - general_vfov(g))),
        rel_cx=abs(pcx / p.width - gcx / g.width),
        rel_cy=abs(pcy / p.height - gcy / g.height),
    )
