"""The unified spherical camera model (Mei / Barreto), a common fisheye model."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._backend import namespace
from ._base import Array, BoolArray, FloatArray, override
from ._grid import BLOCK, NO_PIXELS, pixels_around, row_blocks, working_dtype
from ._intrinsic import IntrinsicCamera, Parameter

__all__ = ["UnifiedSpherical"]


#: Mirror parameters calibration starts from.
_XI_STARTS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
#: Grid fast path, by dtype (float64, float32): pixels within this angle (rad) of the pole
#: behind the camera are left to the generic kernel ...
_POLE_ANGLE = {False: 1e-2, True: 0.5}
#: ... for ξ > 1, those with ``1 + (1 − ξ²) r² <`` this (the image circle's rim) ...
_RIM = {False: 1e-4, True: 3e-2}
#: ... and those with ``λ_p r`` beyond this (far off-axis, where ``Λ m`` and ``A`` grow
#: like ``λ_p r`` and cancel: rays beyond ~125° for ξ ≈ 1 in float32).
_MAX_RADIUS = {False: 8.0, True: 4.0}


@dataclasses.dataclass(frozen=True)
class UnifiedSpherical(IntrinsicCamera):
    """Unified spherical camera: a unit sphere, then a pinhole shifted back by ``ξ``.

    A unit ray ``s`` projects to ``(fx·sx/(sz + ξ) + cx, fy·sy/(sz + ξ) + cy)``.
    ``ξ = 0`` is the pinhole; ``ξ ≈ 1`` a typical fisheye.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Generalised focal lengths in pixels, ``> 0``.
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``).
    xi : float, optional
        Mirror parameter ``ξ ≥ 0`` (default 0: the pinhole).
    roll, pitch : float, optional
        Orientation to gravity in radians.

    Notes
    -----
    Unprojection is the closed-form lift: with ``m = ((x − cx)/fx, (y − cy)/fy)`` and
    ``r² = |m|²``, ``λ = (ξ + √(1 + (1 − ξ²) r²)) / (1 + r²)`` and ``s = (λ m, λ − ξ)``.
    A pixel is valid where the square root is real (for ``ξ > 1`` the image is a disc)
    and a ray is valid before the fold: ``sz > −1/ξ`` for ``ξ > 1``, ``sz + ξ > 0``
    otherwise.

    References
    ----------
    C. Mei and P. Rives, "Single View Point Omnidirectional Camera Calibration from
    Planar Grids", ICRA 2007.
    """

    model = "unified"
    parameters = (Parameter("xi", low=0.0, typical=(0.0, 1.0), starts=_XI_STARTS),)
    mirror_symmetric = True
    quarter_turn_symmetric = True
    special_cases = ("pinhole",)

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    xi: float = 0.0
    roll: float = 0.0
    pitch: float = 0.0

    @classmethod
    def max_vfov(cls, parameters: Any = None) -> float:
        """``2·θmax``: ``θmax = acos(−ξ)`` for ``ξ ≤ 1``, ``acos(−1/ξ)`` for ``ξ > 1``."""
        xi = cls.parameter_values(parameters)["xi"]
        return 2 * (math.acos(-xi) if xi <= 1 else math.acos(-1.0 / xi))

    @override
    @classmethod
    def _focal_for_vfov(cls, height: int, vfov: float, parameters: dict[str, float]) -> float:
        half = vfov / 2.0
        return (height / 2.0) * (math.cos(half) + parameters["xi"]) / math.sin(half)

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        xp = namespace(sx, sy, sz)
        xi = self.xi
        norm = xp.sqrt(sx * sx + sy * sy + sz * sz)
        den = sz + xi * norm
        # Before the fold: sz/|s| > −1/ξ for ξ > 1, sz/|s| + ξ > 0 otherwise (both say
        # den > 0 for ξ ≤ 1); written without dividing by ξ.
        valid = xp.where(xi > 1, sz * xi + norm > 0, den > 0)
        inv = 1.0 / xp.where(valid, den, 1.0)
        return self.fx * sx * inv + self.cx, self.fy * sy * inv + self.cy, valid

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        xp = namespace(x, y)
        mx = (x - self.cx) * (1.0 / self.fx)
        my = (y - self.cy) * (1.0 / self.fy)
        r2 = mx * mx + my * my
        disc = 1.0 + (1.0 - self.xi * self.xi) * r2
        valid = disc > 0
        lam = (self.xi + xp.sqrt(xp.where(valid, disc, 1.0))) / (1.0 + r2)
        return lam * mx, lam * my, lam - self.xi, valid

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        d = sz + self.xi
        inv = 1.0 / (d * d)
        return self.fx * (tx * d - sx * tz) * inv, self.fy * (ty * d - sy * tz) * inv

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """The field of every pixel from per-row and per-column terms, in the output dtype.

        Written relative to the pole ``p = ±a`` in front (``p_z ≥ 0``), so that nothing
        cancels near it: with ``m = ((x − cx)/fx, (y − cy)/fy)``, ``r² = |m|²``,
        ``λ_p = p_z + ξ``, ``A = p_xy − λ_p m`` and ``B = p_xy + λ_p m`` (per column in
        ``x``, per row in ``y``), the lift's ``λ`` is ``λ_p + Λ`` with

        ``Λ = (A·B) / (p_z (1 + r²) + ξ r² + √(1 + (1 − ξ²) r²))``

        (the root of the lift's quadratic about ``λ_p``; ``A·B`` and both terms of the
        denominator are sums of a per-column and a per-row part, and the denominator is
        at least the square root). The ray minus the pole is ``e = (Λ m − A, Λ)``, so

        - the latitude is ``±(π/2 − 2 asin(|e|/2))``;
        - the up vector is ``± (fx (A_x + h m_x), fy (A_y + h m_y))`` with ``h = ξ|e|²/2``
          (the derivative of the projection along ``a − (a·s) s``; ``ξ = 0`` gives the
          pinhole's ``K``-form).

        Every term is accurate to a few ε of the dtype relative to its size, also next to
        the pole. Left to the generic kernel: the pixels around the pole's image, those
        within ``_POLE_ANGLE`` (dtype) of the other pole (there ``e`` is nearly ``2p``
        and the up vector's two terms cancel), those with ``λ_p r > _MAX_RADIUS``
        (dtype; far off-axis ``Λ m`` and ``A`` grow like ``λ_p r`` and cancel) and, for ``ξ > 1``,
        the pixels where ``1 + (1 − ξ²) r² < _RIM`` (dtype; the lift's square root is
        ill-conditioned at the rim, and only float64 decides which pixels are inside).
        The float32 field is then within 1e-5 rad of the float64 one (up and latitude;
        at most 7.3e-6 over 10⁴ random cameras with ξ ≤ 3, every orientation and field of
        view, ``benchmarks/fields_accuracy.py``);
        cameras with ``max(fx/fy, fy/fx) > MAX_ASPECT`` are computed in float64 (the up
        vector's absolute errors grow with the pixel aspect ratio).
        """
        h, w = self.height, self.width
        dt = working_dtype(up.dtype, self.fx, self.fy)
        single = dt == np.float32
        xi = self.xi
        a = self.up_direction
        sign = 1.0 if a[2] >= 0 else -1.0
        px, py, pz = (sign * float(c) for c in a)
        lam = pz + xi
        mx = (np.arange(w, dtype=np.float64) + 0.5 - self.cx) * (1.0 / self.fx)
        my = (np.arange(h, dtype=np.float64) + 0.5 - self.cy) * (1.0 / self.fy)
        ax, ay = px - lam * mx, py - lam * my
        c = 1.0 - xi * xi

        def col(v: Array) -> FloatArray:
            return v.astype(dt)[None, :]

        def row(v: Array) -> FloatArray:
            return v.astype(dt)[:, None]

        disc_c, disc_r = col(1.0 + c * mx * mx), row(c * my * my)
        beta_c, beta_r = col(pz * (1.0 + mx * mx) + xi * mx * mx), row(lam * my * my)
        # Scaled by 1/2 throughout: e/2, so that |e/2|² = sin²(angle/2) directly.
        g_c, g_r = col(0.5 * ax * (px + lam * mx)), row(0.5 * ay * (py + lam * my))
        mx_c, my_r = col(mx), row(my)
        hx_c, hy_r = col(0.5 * ax), row(0.5 * ay)
        # Up: sign · (fx A_x + |e/2|² · 2ξ fx m_x, fy A_y + |e/2|² · 2ξ fy m_y).
        ux_c, uy_r = col(sign * self.fx * ax), row(sign * self.fy * ay)
        kx_c, ky_r = col(sign * 2.0 * xi * self.fx * mx), row(sign * 2.0 * xi * self.fy * my)
        rim = xi > 1.0
        rim_limit = _RIM[single]
        # Pixels nearer than _POLE_ANGLE to the other pole −p: |e/2|² > cos²(angle/2).
        far_pole = math.cos(_POLE_ANGLE[single] / 2.0) ** 2
        check_far = self._may_see(-pz, _POLE_ANGLE[single])
        # Rows (blocks) that reach r > _MAX_RADIUS need a per-pixel test.
        max_r = _MAX_RADIUS[single] / lam if lam > 1e-100 else math.inf
        max_r2 = max_r * max_r
        mx2, my2 = mx * mx, my * my
        mx2_c, my2_r = col(mx2), row(my2)
        check_r2 = my2 + mx2.max() > max_r2
        left: list[NDArray[np.intp]] = []
        rows = min(h, max(1, BLOCK // w))
        t1f, t2f, t3f, t4f = (np.empty((rows, w), dtype=dt) for _ in range(4))
        mask_f = np.empty((rows, w), dtype=bool)
        valid[...] = True
        with np.errstate(all="ignore"):
            for i0, i1 in row_blocks(h, w):
                n = i1 - i0
                t1, t2, t3, t4, mask = t1f[:n], t2f[:n], t3f[:n], t4f[:n], mask_f[:n]
                lat = latitude[i0:i1]
                if check_r2[i0:i1].any():
                    np.add(mx2_c, my2_r[i0:i1], out=t1)
                    np.greater(t1, max_r2, out=mask)
                    if mask.any():
                        left.append(np.flatnonzero(mask) + i0 * w)
                np.add(disc_c, disc_r[i0:i1], out=t1)
                if rim:
                    ok = valid[i0:i1]
                    np.greater_equal(t1, -rim_limit, out=ok)
                    np.less(t1, rim_limit, out=mask)
                    mask &= ok
                    if mask.any():
                        left.append(np.flatnonzero(mask) + i0 * w)
                np.sqrt(t1, out=t1)
                np.add(beta_c, beta_r[i0:i1], out=t2)
                t1 += t2  # the denominator
                np.add(g_c, g_r[i0:i1], out=t2)
                t2 /= t1  # Λ/2
                np.multiply(t2, mx_c, out=t1)
                t1 -= hx_c
                t1 *= t1
                np.multiply(t2, my_r[i0:i1], out=t3)
                t3 -= hy_r[i0:i1]
                t3 *= t3
                t2 *= t2
                t1 += t3
                t1 += t2  # |e/2|²
                if check_far:
                    np.greater(t1, far_pole, out=mask)
                    if mask.any():
                        left.append(np.flatnonzero(mask) + i0 * w)
                np.sqrt(t1, out=t2)
                np.arcsin(t2, out=t2)
                np.multiply(t2, -2.0 * sign, out=lat)
                lat += sign * (math.pi / 2)
                np.multiply(t1, kx_c, out=t2)
                t2 += ux_c
                np.multiply(t1, ky_r[i0:i1], out=t3)
                t3 += uy_r[i0:i1]
                np.multiply(t2, t2, out=t1)
                np.multiply(t3, t3, out=t4)
                t1 += t4
                np.sqrt(t1, out=t1)
                np.divide(t2, t1, out=up[i0:i1, :, 0])
                np.divide(t3, t1, out=up[i0:i1, :, 1])
        # The pole's own pixel: p projects to m = p_xy / λ_p.
        if lam > 0:
            pole = [(self.cx + self.fx * px / lam, self.cy + self.fy * py / lam)]
            left.append(pixels_around(pole, w, h))
        return np.concatenate(left) if left else NO_PIXELS

    def _may_see(self, z: float, margin: float) -> bool:
        """Whether a pixel's ray may come within ``margin`` rad of a direction with ``z``.

        Rays of valid pixels lie before the fold, at most ``acos(−ξ)`` (``acos(−1/ξ)`` for
        ``ξ > 1``) off the optical axis.
        """
        fold = math.acos(-self.xi) if self.xi <= 1 else math.acos(-1.0 / self.xi)
        return math.acos(max(-1.0, min(1.0, z))) < fold + margin
