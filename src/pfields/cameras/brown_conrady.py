"""The Brown–Conrady camera: OpenCV's radial, tangential and thin-prism distortion."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ._base import FloatArray, override
from ._distortion import Distortion
from ._distortion_grid import opencv_matrices, written
from ._distortion_lens import DistortionLens
from ._intrinsic import Parameter

__all__ = ["BrownConrady"]

#: OpenCV's order of the 12 ``distCoeffs``.
_OPENCV_ORDER = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")


@dataclasses.dataclass(frozen=True)
class BrownConrady(DistortionLens):
    """Pinhole camera with OpenCV's distortion (``cv2.projectPoints``' ``distCoeffs``).

    A ray in front of the camera has the undistorted point ``(x, y) = (sx, sy)/sz``,
    ``r² = x² + y²``; it lands at ``(fx·x'' + cx, fy·y'' + cy)`` with

    ``x'' = x·R + 2p1·xy + p2·(r² + 2x²) + s1·r² + s2·r⁴``,
    ``y'' = y·R + p1·(r² + 2y²) + 2p2·xy + s3·r² + s4·r⁴``,
    ``R = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)``.

    The dataclass fields follow OpenCV's order, so ``BrownConrady(w, h, fx, fy, cx, cy,
    *dist)`` takes OpenCV's 4-, 5-, 8- or 12-coefficient ``distCoeffs`` as they are (with
    ``cx, cy`` in pfields pixels, OpenCV's plus 0.5). COLMAP's ``SIMPLE_RADIAL`` (``k``),
    ``RADIAL`` (``k1, k2``), ``OPENCV`` (``k1, k2, p1, p2``) and ``FULL_OPENCV``
    (``k1, k2, p1, p2, k3, k4, k5, k6``) are its special cases; with every coefficient 0 it
    is the pinhole.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    k1, k2, k3 : float, optional
        Radial coefficients of the numerator (default 0).
    p1, p2 : float, optional
        Tangential (decentering) coefficients (default 0).
    k4, k5, k6 : float, optional
        Radial coefficients of the denominator, OpenCV's rational model (default 0).
    s1, s2, s3, s4 : float, optional
        Thin-prism coefficients (default 0).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    Valid rays are those in front of the camera whose undistorted point lies inside the
    ``fold_radius`` disc: before the distortion folds back (``d r''/d r = 0``, e.g.
    ``r = 1/√(−3 k1)`` for ``k1 < 0`` alone), before a pole of the rational factor, and where
    the tangential and prism terms keep the map one-to-one. Pixels beyond the fold's image
    are invalid, never given a wrong ray (see ``pfields.cameras._distortion``).
    Unprojection is Newton's method with the analytic Jacobian, one-dimensional for a
    purely radial distortion. Flips, quarter turns and (with ``fx == fy``) rotations keep
    the model: the vectors ``(p2, p1)``, ``(s1, s3)`` and ``(s2, s4)`` turn with the image.
    """

    model = "brown_conrady"
    # The default estimate set is OPENCV's, k1 k2 p1 p2: a real lens has tangential terms
    # and a field determines them (±5e-4 at 160×120 and 2° of noise), so holding them at 0
    # would bias roll and pitch. k3…k6 trade with k1, k2 and the focal over an image's
    # radii (held at 0, k1 and k2 are those of the closest two-term curve), s1…s4 with p1,
    # p2 and the principal point: estimate them by name, with priors.
    parameters = (
        Parameter("k1", typical=(-0.3, 0.1), starts=(-0.1, 0.0, 0.1)),
        Parameter("k2", typical=(-0.03, 0.06), starts=(0.0,)),
        Parameter("p1", typical=(-2e-3, 2e-3)),
        Parameter("p2", typical=(-2e-3, 2e-3)),
        Parameter("k3", typical=(-0.01, 0.01), estimated=False),
        Parameter("k4", typical=(-0.05, 0.05), estimated=False),
        Parameter("k5", typical=(-0.01, 0.01), estimated=False),
        Parameter("k6", typical=(-0.01, 0.01), estimated=False),
        Parameter("s1", typical=(-1e-3, 1e-3), estimated=False),
        Parameter("s2", typical=(-1e-3, 1e-3), estimated=False),
        Parameter("s3", typical=(-1e-3, 1e-3), estimated=False),
        Parameter("s4", typical=(-1e-3, 1e-3), estimated=False),
    )
    special_cases = ("pinhole",)
    _directional = ("p1", "p2", "s1", "s2", "s3", "s4")

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    k5: float = 0.0
    k6: float = 0.0
    s1: float = 0.0
    s2: float = 0.0
    s3: float = 0.0
    s4: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @override
    def _distortion(self) -> Distortion:
        c = self._coefficient
        return Distortion(
            (c("k1"), c("k2"), c("k3")),
            (c("k4"), c("k5"), c("k6")),
            c("p1"),
            c("p2"),
            (c("s1"), c("s2"), c("s3"), c("s4")),
        )

    @override
    def _opencv_table(
        self, cv2: Any, pinhole: Any, i0: int, i1: int, px: FloatArray, py: FloatArray
    ) -> bool:
        """``cv2.initUndistortRectifyMap`` with the 12 ``distCoeffs`` (the same map)."""
        source, target = opencv_matrices(self, pinhole, i0)
        dist = np.array([getattr(self, n) for n in _OPENCV_ORDER], dtype=np.float64)
        size = (pinhole.width, i1 - i0)
        out = cv2.initUndistortRectifyMap(source, dist, None, target, size, cv2.CV_32FC1, px, py)
        return written(out, px, py)
