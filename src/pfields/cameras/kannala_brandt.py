"""The Kannala–Brandt camera: OpenCV's fisheye model, the equidistant fisheye at k = 0."""

from __future__ import annotations

import dataclasses
import math

from ._base import override
from ._distortion import Distortion
from ._distortion_lens import DistortionLens
from ._intrinsic import Parameter

__all__ = ["KannalaBrandt"]


@dataclasses.dataclass(frozen=True)
class KannalaBrandt(DistortionLens):
    """Kannala–Brandt fisheye (``cv2.fisheye``): image radius a polynomial in the angle.

    A unit ray at ``θ`` off the optical axis, azimuth ``e``, lands at
    ``(fx, fy)·θd·e + (cx, cy)`` with ``θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)``.
    With every ``k = 0`` it is the equidistant fisheye ``r = f θ``.

    OpenCV's fisheye model (``K``, ``D = (k1, k2, k3, k4)``), COLMAP's ``OPENCV_FISHEYE``
    (``k1…k4``), ``RADIAL_FISHEYE`` (``k1, k2``), ``SIMPLE_RADIAL_FISHEYE`` (``k1``) and the
    equidistant ``FISHEYE`` and ``SIMPLE_FISHEYE`` are this model (COLMAP's ``SIMPLE_*``
    names have ``fx = fy``).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels (pixels per radian at the centre), ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    k1, k2, k3, k4 : float, optional
        Coefficients of ``θ³, θ⁵, θ⁷, θ⁹`` (default 0: equidistant).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    Unlike OpenCV and COLMAP, which take ``θ = atan(r)`` of the perspective point and so
    stop at 90°, the angle is ``atan2(|(sx, sy)|, sz)``: rays up to ``θ < π`` (a 360° field
    of view) are imaged. Valid rays are those before ``θ = fold_radius``, the first root of
    ``dθd/dθ = 1 + 3k1 θ² + 5k2 θ⁴ + 7k3 θ⁶ + 9k4 θ⁸`` (or π); pixels beyond its image
    are invalid. Unprojection solves ``θd(θ) = r`` by Newton's method (safeguarded by
    bisection).

    References
    ----------
    J. Kannala and S. S. Brandt, "A Generic Camera Model and Calibration Method for
    Conventional, Wide-Angle, and Fish-Eye Lenses", TPAMI 2006.
    """

    model = "kannala_brandt"
    # The default estimate set is k1: k2, k3, k4 trade with k1 and the focal over an image's
    # angles (on the demo's smooth noise k1 and k2 free miss k1 = 0.05 by 0.05), so they are
    # held at 0 and k1 is that of the closest one-term curve; estimate them by name.
    parameters = (
        Parameter("k1", typical=(-0.05, 0.1), starts=(0.0, -0.03, 0.08)),
        Parameter("k2", typical=(-0.02, 0.02), estimated=False),
        Parameter("k3", typical=(-5e-3, 5e-3), estimated=False),
        Parameter("k4", typical=(-1e-3, 1e-3), estimated=False),
    )
    equidistant = True
    #: Toward the backward axis ``g = θ_d/sin θ`` grows like ``1/sin θ`` and the up
    #: vector's two terms cancel: the float32 grid path computes rays beyond 150° in float64.
    _f32_max_angle = math.radians(150)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    k4: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @override
    def _distortion(self) -> Distortion:
        c = self._coefficient
        return Distortion((c("k1"), c("k2"), c("k3"), c("k4")))
