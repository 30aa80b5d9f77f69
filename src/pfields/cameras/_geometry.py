"""Geometry of any camera: fields of view, the principal point, focal from FoV*.

One implementation of each, used by metrics, calibration, interop, the dataset job and the
torch layer.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import check_finite, check_image_size
from ..errors import InvalidInputError
from ._base import Camera, check_camera

__all__ = ["centered_vfov", "focal_from_general_vfov", "general_vfov", "principal_point"]


def _angle(xy: list[list[float]], camera: Camera) -> float | None:
    """Angle (radians) between the rays through two pixels, or None if one is undefined."""
    with np.errstate(all="ignore"):
        rays, valid = camera._unproject(np.array(xy, dtype=np.float64))
    if not (valid.all() and np.isfinite(rays).all()):
        return None
    r1, r2 = rays[0], rays[1]
    return float(math.atan2(float(np.linalg.norm(np.cross(r1, r2))), float(r1 @ r2)))


def general_vfov(camera: Camera) -> float:
    """General vertical field of view FoV* of any camera, radians.

    Parameters
    ----------
    camera : Camera
        Any pfields camera model, including [`Warped`][pfields.Warped].

    Returns
    -------
    float
        The angle in ``[0, π]`` between the viewing rays through the midpoints of the top
        and bottom image edges, ``(W/2, 0)`` and ``(W/2, H)``.

    Raises
    ------
    InvalidInputError
        When the camera cannot unproject one of the two edge midpoints (e.g. a fisheye
        whose image circle does not reach the top or bottom edge).

    Notes
    -----
    For a centred pinhole it equals the vfov ``2·atan(H / (2 fy))``; for a shifted
    principal point it is the PerspectiveFields "general vfov". The angle is
    ``atan2(‖r1 × r2‖, r1 · r2)``, exact for every angle.

    Examples
    --------
    >>> import math, pfields as pf
    >>> round(math.degrees(pf.general_vfov(pf.Pinhole.from_degrees(64, 48, vfov_deg=60))), 9)
    60.0
    """
    cam = check_camera(camera)
    xy = [[cam.width / 2.0, 0.0], [cam.width / 2.0, float(cam.height)]]
    angle = _angle(xy, cam)
    if angle is None:
        with np.errstate(all="ignore"):
            rays, valid = cam._unproject(np.array(xy))
        valid = valid & np.isfinite(rays).all(axis=-1)
        which = " and ".join(
            n for n, ok in zip(("top (W/2, 0)", "bottom (W/2, H)"), valid, strict=True) if not ok
        )
        raise InvalidInputError(
            f"general_vfov is undefined for this {type(cam).__name__}: it cannot unproject "
            f"the {which} edge midpoint"
        )
    return angle


def centered_vfov(camera: Camera) -> float:
    """Vertical field of view about the principal point, radians.

    The angle between the rays through ``(cx, cy − H/2)`` and ``(cx, cy + H/2)``, with
    ``(cx, cy)`` the [`principal_point`][pfields.cameras._geometry.principal_point]: the pinhole's
    ``2·atan(H / (2 fy))``, the
    ``vfov`` of ``from_fov`` below 180° and ``H / fy`` for an equirectangular camera. This
    is the ``vfov`` whose standard error [`pfields.calibrate`][pfields.calibrate] reports.

    Parameters
    ----------
    camera : Camera
        Any pfields camera.

    Returns
    -------
    float
        Radians in ``[0, π]``; NaN if a ray does not exist (outside a fisheye's image
        circle) or the camera has no principal point.
    """
    cam = check_camera(camera)
    try:
        cx, cy = principal_point(cam)
    except InvalidInputError:
        return math.nan
    angle = _angle([[cx, cy - cam.height / 2], [cx, cy + cam.height / 2]], cam)
    return math.nan if angle is None else angle


def principal_point(camera: Camera) -> tuple[float, float]:
    """The image of the optical axis, in pixels: ``(cx, cy)`` of any camera.

    Parameters
    ----------
    camera : Camera
        Any pfields camera; for [`Warped`][pfields.Warped], the homography applied to the
        base camera's principal point.

    Returns
    -------
    (float, float)
        Pixel coordinates (pixel centres at ``+0.5``) of the projection of the ray
        ``(0, 0, 1)``.

    Raises
    ------
    InvalidInputError
        When the optical axis does not project into the image plane (a homography that
        sends it beyond the line at infinity).
    """
    cam = check_camera(camera)
    with np.errstate(all="ignore"):
        xy, valid = cam._project(np.array([0.0, 0.0, 1.0]))
    if not (bool(valid) and np.isfinite(xy).all()):
        raise InvalidInputError(
            "camera has no principal point: its optical axis does not project into the image plane"
        )
    return float(xy[0]), float(xy[1])


def focal_from_general_vfov(
    general_vfov: float, width: int, height: int, cx: float, cy: float
) -> float:
    """Square-pixel pinhole focal (pixels) whose FoV* is ``general_vfov`` radians.

    Parameters
    ----------
    general_vfov : float
        FoV* in radians, in ``(0, π)``.
    width, height : int
        Image size in pixels.
    cx, cy : float
        Principal point in pixels.

    Returns
    -------
    float
        The focal length in pixels.

    Raises
    ------
    InvalidInputError
        When no focal length gives that FoV* with this principal point.

    Notes
    -----
    With ``a = W/2 − cx``, ``b1 = −cy``, ``b2 = H − cy`` and ``t = √(f² + a²)``, the rays
    ``(a, b1, f)`` and ``(a, b2, f)`` make the angle ``atan2(H t, t² + b1 b2)``. Solving
    ``t² − H cot(fov) t + b1 b2 = 0`` for its larger root gives the branch on which FoV*
    decreases as the focal length grows (the only branch when ``0 ≤ cy ≤ H``).
    """
    fov = check_finite("general_vfov", general_vfov)
    if not 0.0 < fov < math.pi:
        raise InvalidInputError(f"general_vfov must lie in (0, π) radians; got {fov:g}")
    width, height = check_image_size(width, height)
    cx, cy = check_finite("cx", cx), check_finite("cy", cy)
    a = width / 2.0 - cx
    b1, b2 = -cy, height - cy
    cot = math.cos(fov) / math.sin(fov)
    disc = (height * cot) * (height * cot) - 4.0 * b1 * b2
    t = (height * cot + math.sqrt(disc)) / 2.0 if disc >= 0 else -math.inf
    f2 = t * t - a * a
    if not (t > 0 and f2 > 0):
        # The widest FoV*: the angle atan2(H t, t² + b1 b2) peaks at t = √(b1 b2) (a
        # principal point above or below the image) or at f → 0 (t = |a|).
        peak = max(abs(a), math.sqrt(b1 * b2) if b1 * b2 > 0 else 0.0)
        widest = math.atan2(height * peak, peak * peak + b1 * b2)
        raise InvalidInputError(
            f"general_vfov = {math.degrees(fov):g}° is wider than any pinhole with this "
            f"principal point sees (the widest possible is {math.degrees(widest):.3f}°)"
        )
    if not math.isfinite(f2):
        raise InvalidInputError(
            f"general_vfov = {fov:g} rad is too narrow for a focal length in float range"
        )
    return math.sqrt(f2)
