"""``py360convert.e2p`` arguments ↔ a pfields camera plus yaw.

Conventions of ``py360convert.e2p(e_img, fov_deg, u_deg, v_deg, out_hw, in_rot_deg)``
(read from ``py360convert/e2p.py`` and ``utils.xyzpers``, pinned by the tests against
``e2p`` itself):

- output pixel ``(i, j)`` looks along ``(x_j, −y_i, 1)`` with
  ``x = linspace(−tan(h_fov/2), tan(h_fov/2), W)``: **integer pixel centres** and a focal
  length ``fx = (W − 1) / (2·tan(h_fov/2))``, ``fy = (H − 1) / (2·tan(v_fov/2))`` (so its
  "fov" is the angle between the first and last pixel *centres*, not the image edges);
  the principal point is the image centre ``(W/2, H/2)`` in pfields coordinates;
- ``fov_deg`` is one number (``h_fov = v_fov``) or ``(h_fov_deg, v_fov_deg)``;
- ``u_deg`` is pfields' yaw (``> 0`` looks right), ``v_deg`` the pitch (``> 0`` looks up),
  ``in_rot_deg`` the roll (same sign as pfields'), all in degrees;
- the panorama is pfields' [`panorama`][pfields.cameras.Equirectangular.panorama] at yaw 0.

This module does not import py360convert.
"""

from __future__ import annotations

import math
from typing import Any

from .._checks import check_finite, check_size
from ..cameras import Pinhole
from ..errors import InvalidInputError, InvalidTypeError

__all__ = ["camera_from_e2p", "e2p_from_camera"]


def _fov(name: str, value: Any) -> float:
    v = check_finite(name, value)
    if not 0.0 < v < 180.0:
        raise InvalidInputError(f"{name} must lie in (0, 180) degrees; got {v:g}")
    return math.radians(v)


def camera_from_e2p(
    *,
    fov_deg: float | tuple[float, float],
    u_deg: float,
    v_deg: float,
    out_hw: tuple[int, int],
    in_rot_deg: float = 0.0,
) -> tuple[Pinhole, float]:
    """The pfields camera and yaw of the view ``py360convert.e2p`` renders.

    Parameters
    ----------
    fov_deg : float or (float, float)
        ``e2p``'s field of view in degrees: one value, or ``(h_fov_deg, v_fov_deg)``.
    u_deg, v_deg : float
        Horizontal and vertical viewing angles, degrees (``v_deg`` in ``[−90, 90]``).
    out_hw : (int, int)
        Output ``(height, width)``, each ``≥ 2``.
    in_rot_deg : float, optional
        In-plane rotation, degrees.

    Returns
    -------
    camera : Pinhole
        ``fx = (W − 1) / (2 tan(h_fov/2))``, ``fy = (H − 1) / (2 tan(v_fov/2))``,
        ``cx = W/2``, ``cy = H/2``, ``roll = in_rot``, ``pitch = v`` (radians).
    yaw : float
        ``u`` in radians: render with ``pfields.render(pano, camera, yaw=yaw)`` (or use
        [`pfields.cameras.camera_from_world`][pfields.cameras.camera_from_world]) to look the same
        way.

    Examples
    --------
    >>> from pfields.interop import py360convert
    >>> cam, yaw = py360convert.camera_from_e2p(
    ...     fov_deg=(90, 60), u_deg=30, v_deg=10, out_hw=(48, 64)
    ... )
    >>> round(cam.fx, 6), cam.cx, round(yaw, 6)
    (31.5, 32.0, 0.523599)
    """
    if isinstance(fov_deg, tuple | list):
        if len(fov_deg) != 2:
            raise InvalidInputError(
                f"fov_deg must be a number or (h_fov_deg, v_fov_deg); got {fov_deg!r}"
            )
        h_fov = _fov("fov_deg[0]", fov_deg[0])
        v_fov = _fov("fov_deg[1]", fov_deg[1])
    else:
        h_fov = v_fov = _fov("fov_deg", fov_deg)
    if not (isinstance(out_hw, tuple | list) and len(out_hw) == 2):
        raise InvalidTypeError(f"out_hw must be (height, width); got {out_hw!r}")
    h = check_size("out_hw[0]", out_hw[0])
    w = check_size("out_hw[1]", out_hw[1])
    if h < 2 or w < 2:
        raise InvalidInputError(
            f"out_hw must be at least (2, 2): e2p's focal is (size − 1) / (2 tan(fov/2)); "
            f"got {(h, w)}"
        )
    pitch_d = check_finite("v_deg", v_deg)
    if not -90.0 <= pitch_d <= 90.0:
        raise InvalidInputError(f"v_deg must lie in [-90, 90] degrees; got {pitch_d:g}")
    yaw = math.radians(check_finite("u_deg", u_deg))
    roll_d = check_finite("in_rot_deg", in_rot_deg)
    if not -360.0 <= roll_d <= 360.0:
        raise InvalidInputError(f"in_rot_deg must lie in [-360, 360] degrees; got {roll_d:g}")
    roll = math.radians(roll_d)
    fx = (w - 1) / (2.0 * math.tan(h_fov / 2.0))
    fy = (h - 1) / (2.0 * math.tan(v_fov / 2.0))
    cam = Pinhole(w, h, fx, fy, w / 2.0, h / 2.0, roll=roll, pitch=math.radians(pitch_d))
    return cam, yaw


def e2p_from_camera(camera: Pinhole, yaw: float = 0.0) -> dict[str, Any]:
    """The ``py360convert.e2p`` keyword arguments that render a pfields pinhole.

    Parameters
    ----------
    camera : Pinhole
        With a centred principal point ``(W/2, H/2)`` (to 1e-9 pixels; e2p has no other)
        and a size of at least 2 × 2.
    yaw : float, optional
        Radians, ``> 0`` turns right.

    Returns
    -------
    dict
        ``fov_deg=(h_fov_deg, v_fov_deg)``, ``u_deg``, ``v_deg``, ``out_hw=(H, W)``,
        ``in_rot_deg``: call ``py360convert.e2p(pano, **kwargs)``.

    Raises
    ------
    InvalidInputError
        For a shifted principal point or an image smaller than 2 × 2.
    """
    if not isinstance(camera, Pinhole):
        raise InvalidTypeError(
            f"camera must be a Pinhole (e2p renders pinhole views); got {type(camera).__name__}"
        )
    c = camera
    if abs(c.cx - c.width / 2.0) > 1e-9 or abs(c.cy - c.height / 2.0) > 1e-9:
        raise InvalidInputError(
            f"e2p renders a centred principal point ({c.width / 2:g}, {c.height / 2:g}); "
            f"got ({c.cx:g}, {c.cy:g}) — crop the rendered view instead"
        )
    if c.width < 2 or c.height < 2:
        raise InvalidInputError(f"e2p needs at least 2 × 2 pixels; got {c.width} × {c.height}")
    y = check_finite("yaw", yaw)
    return {
        "fov_deg": (
            math.degrees(2.0 * math.atan((c.width - 1) / (2.0 * c.fx))),
            math.degrees(2.0 * math.atan((c.height - 1) / (2.0 * c.fy))),
        ),
        "u_deg": math.degrees(y),
        "v_deg": math.degrees(c.pitch),
        "out_hw": (c.height, c.width),
        "in_rot_deg": math.degrees(c.roll),
    }
