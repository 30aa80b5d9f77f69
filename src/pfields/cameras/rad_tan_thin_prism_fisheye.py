"""The FisheyeRadTanThinPrism camera (Meta's Aria glasses, "Fisheye624")."""

from __future__ import annotations

import dataclasses

from ._base import override
from ._distortion import Distortion
from ._distortion_lens import DistortionLens
from ._intrinsic import Parameter

__all__ = ["RadTanThinPrismFisheye"]


@dataclasses.dataclass(frozen=True)
class RadTanThinPrismFisheye(DistortionLens):
    """Kannala–Brandt radial distortion, then tangential and thin-prism terms.

    A unit ray at ``θ`` off the optical axis, azimuth ``e``, first gets the radial image
    ``(x, y) = θ (1 + k1 θ² + k2 θ⁴ + … + k6 θ¹²)·e``; with ``r² = x² + y²`` it lands at
    ``(fx·x'' + cx, fy·y'' + cy)``,

    ``x'' = x + 2p1·xy + p2·(r² + 2x²) + s1·r² + s2·r⁴``,
    ``y'' = y + p1·(r² + 2y²) + 2p2·xy + s3·r² + s4·r⁴``

    (OpenCV's tangential and thin-prism terms, applied after the radial distortion). This
    is COLMAP's ``RAD_TAN_THIN_PRISM_FISHEYE`` and Project Aria's ``FisheyeRadTanThinPrism``,
    whose parameters ``k0…k5, p0, p1, s0…s3`` are ``k1…k6``, ``p2, p1`` (Aria's ``p0``
    multiplies ``r² + 2x²``) and ``s1…s4``. With ``p = s = 0`` and ``k5 = k6 = 0`` it is
    [`KannalaBrandt`][pfields.cameras.KannalaBrandt].

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    k1, k2, k3, k4, k5, k6 : float, optional
        Radial coefficients of ``θ³ … θ¹³`` (default 0).
    p1, p2 : float, optional
        Tangential coefficients (default 0).
    s1, s2, s3, s4 : float, optional
        Thin-prism coefficients (default 0).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    Rays up to ``θ < π`` are imaged (COLMAP stops at 90°). The validity domain is the
    ``fold_radius`` disc of ``θ·e`` on which the composed distortion keeps its orientation
    (see ``pfields.cameras._distortion``); unprojection is Newton's method with the
    analytic Jacobian of the composition. Flips, quarter turns and (with ``fx == fy``)
    rotations keep the model, turning ``(p2, p1)``, ``(s1, s3)``, ``(s2, s4)``.

    References
    ----------
    Project Aria, "Camera intrinsic models" (projectaria_tools documentation).
    """

    model = "rad_tan_thin_prism_fisheye"
    # The default estimate set is k1 k2 p1 p2 s1 s3 (COLMAP's THIN_PRISM_FISHEYE less k3,
    # k4): a real prism lens has tangential and prism terms. A field alone does not
    # separate them from each other and the principal point (with all free, roll is 20×
    # less certain), so they carry priors of a real lens's spread (1e-3). k2 is estimated
    # with a prior of its typical spread (0.02): held, a typical k2 biased roll and pitch
    # by 3–7× the bound (docs/calibration.md, session 32); k3, k4 trade with k1, k2 and the
    # focal (k2–k3 correlate at −0.993; estimated too, a quarter of the fits ran out of
    # budget). s2, s4 (r⁴ prism terms, not in COLMAP's model, whose lenses have them 0)
    # trade with s1, s3; their typical range follows the radial terms' fall-off (5×
    # smaller than s1, s3).
    parameters = (
        Parameter("k1", typical=(-0.05, 0.1), starts=(0.0, -0.03, 0.08)),
        Parameter("k2", typical=(-0.02, 0.02), prior=0.02),
        Parameter("k3", typical=(-5e-3, 5e-3), estimated=False),
        Parameter("k4", typical=(-1e-3, 1e-3), estimated=False),
        Parameter("k5", typical=(-2e-4, 2e-4), estimated=False),
        Parameter("k6", typical=(-5e-5, 5e-5), estimated=False),
        Parameter("p1", typical=(-1e-3, 1e-3), prior=1e-3),
        Parameter("p2", typical=(-1e-3, 1e-3), prior=1e-3),
        Parameter("s1", typical=(-1e-3, 1e-3), prior=1e-3),
        Parameter("s2", typical=(-2e-4, 2e-4), estimated=False),
        Parameter("s3", typical=(-1e-3, 1e-3), prior=1e-3),
        Parameter("s4", typical=(-2e-4, 2e-4), estimated=False),
    )
    special_cases = ("kannala_brandt",)
    equidistant = True
    _directional = ("p1", "p2", "s1", "s2", "s3", "s4")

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
    k5: float = 0.0
    k6: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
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
            (c("k1"), c("k2"), c("k3"), c("k4"), c("k5"), c("k6")),
            (),
            c("p1"),
            c("p2"),
            (c("s1"), c("s2"), c("s3"), c("s4")),
            after_radial=True,
        )
