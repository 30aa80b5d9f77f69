"""The base of the distortion models: a ray's undistorted point, moved by its distortion.

A [`DistortionLens`][pfields.cameras._distortion_lens.DistortionLens] maps a unit ray to
its undistorted point (perspective or equidistant plane) and that point through its
[`Distortion`][pfields.cameras._distortion.Distortion]; pixel
``= (fx, fy)·D + (cx, cy)``. A radial distortion is a radial model (the 1-D inverse
``u P(u²) = r``, from a Hermite table of the inverse for large arrays, safeguarded by
bisection); with tangential or prism terms the inverse is Newton's method with the
analytic 2×2 Jacobian. A pixel is valid when the undistorted point found lies inside the
fold's disc, with a positive Jacobian determinant there, and projects back to within
``ROUND_TRIP_PIXELS``. The whole-image shortcuts (a field's first guesses, the undistortion
maps) are in ``_distortion_grid``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .._backend import is_array, namespace, requires_grad, to_numpy
from ..limits import COORDINATE_LIMIT
from ._base import Array, BoolArray, Camera, FloatArray, override
from ._distortion import CONDITION_LIMIT, PERSPECTIVE_LIMIT, Distortion, fold_radius
from ._distortion_field import fill_grid
from ._distortion_grid import pinhole_pixels
from ._distortion_solve import TABLE_MIN, TOLERANCE, hermite, undistort
from ._grid import row_blocks
from ._lens import RadialLens, vectors
from ._math import norm2, ratio, sin_cos, sin_minus_x_cos, x_over_sin
from ._undistort import (
    NEWTON,
    ROUND_TRIP_PIXELS,
    Domain,
    host_domain,
    inside_fold_image,
    undistort_any,
)

__all__ = ["ROUND_TRIP_PIXELS", "DistortionLens"]

#: Intervals of the table of the radial inverse (Newton's first guess).
_TABLE_NODES = 512
#: Iterations of the safeguarded solvers.
_SAFEGUARDED = 200
_EPS = float(np.finfo(np.float64).eps)
#: ``_radial_image`` is taken this far (relative) inside the radial limit.
_INSIDE_LIMIT = 1e-12


class DistortionLens(RadialLens):
    """Base of the models defined by a distortion of an undistorted plane (module docstring).

    Subclasses set ``equidistant`` and implement ``_distortion``.
    """

    #: The undistorted plane: equidistant ``θ · e`` (True) or perspective ``(sx, sy)/sz``.
    equidistant: ClassVar[bool] = False
    #: The own parameters that turn with the image (tangential and prism).
    _directional: ClassVar[tuple[str, ...]] = ()

    def _distortion(self) -> Distortion:
        """The camera's distortion map."""
        raise NotImplementedError

    @functools.cached_property
    def _terms(self) -> Distortion:
        return self._distortion()

    def _coefficient(self, name: str) -> Any:
        """The parameter ``name`` as the distortion map takes it.

        On the generic route an array that is zero in every camera and records no
        gradient is the number 0 (a structural choice made once per batch: the map skips
        the term, its values unchanged).
        """
        value = getattr(self, name)
        if is_array(value) and not requires_grad(value) and not np.any(to_numpy(value)):
            return 0.0
        return value

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """Twice the largest angle the model images: the fold radius as an angle."""
        values = cls.parameter_values(parameters)
        unit = cls._unit(**values)
        rc = unit.fold_radius
        return 2.0 * (rc if cls.equidistant else math.atan(rc))

    @override
    def _turned(self, q: Array) -> dict[str, float]:
        """``(p2, p1)``, ``(s1, s3)`` and ``(s2, s4)`` are vectors of the normalised plane."""
        if not self._directional:
            return {}
        t = self._terms
        s1, s2, s3, s4 = t.s
        p2, p1 = q @ np.array([t.p2, t.p1])
        s1, s3 = q @ np.array([s1, s3])
        s2, s4 = q @ np.array([s2, s4])
        values = {"p1": p1, "p2": p2, "s1": s1, "s2": s2, "s3": s3, "s4": s4}
        return {n: float(values[n]) + 0.0 for n in self._directional}

    # -- the distortion and its fold --------------------------------------------------------

    def _radial(self, t: Array) -> tuple[Array, Array]:
        """``P(t)`` and ``dP/dt``."""
        return self._terms.radial(t)

    def _distort(
        self, x: Array, y: Array, *, jacobian: bool
    ) -> tuple[Array, Array, Array, Array, Array, Array]:
        return self._terms.distort(x, y, jacobian=jacobian)

    @property
    def fold_radius(self) -> float:
        """Radius of the disc of the undistorted plane on which the model is inverted.

        Normalised units of the undistorted plane (``tan θ`` on the perspective plane,
        ``θ`` on the equidistant one): the first fold of the distortion, or the plane's
        limit (module docstring).
        """
        return fold_radius(self._terms, self.equidistant)

    @functools.cached_property
    def _fold_image(self) -> float:
        """Smallest distorted radius of the fold circle: every pixel beyond is invalid.

        For a radial distortion ``u P(u²)`` at the fold radius, the largest distorted
        radius; otherwise the minimum over the circle's image.
        """
        if self._terms.radial_only:
            return self._radial_image
        rc = self.fold_radius
        with np.errstate(all="ignore"):
            phi = np.linspace(0.0, 2 * math.pi, 1024, endpoint=False)
            x, y, *_ = self._distort(rc * np.cos(phi), rc * np.sin(phi), jacobian=False)
        return float(np.hypot(x, y).min())

    @functools.cached_property
    def _radial_limit(self) -> float:
        """Where the radial part ``u P(u²)`` alone folds (the fold radius of a radial model)."""
        if self._terms.radial_only:
            return self.fold_radius
        radial = Distortion(self._terms.numerator, self._terms.denominator)
        return fold_radius(radial, self.equidistant)

    @functools.cached_property
    def _radial_image(self) -> float:
        """``u P(u²)`` at ``_radial_limit``: the largest radius of the radial part.

        Taken just inside the limit: at a pole of ``P`` the value at the limit itself has
        the sign of the denominator's rounding (−1e16 made every pixel invalid).
        """
        u = self._radial_limit * (1.0 - _INSIDE_LIMIT)
        with np.errstate(all="ignore"):
            p, _ = self._radial(np.array([u * u]))
        return float(u * p[0])

    @functools.cached_property
    def _inverse_table(self) -> tuple[float, Array, Array, Array, Array] | None:
        """Cubic Hermite pieces of ``u(r)`` over the image's radii: Newton's first guess.

        ``u`` and ``du/dr = 1/(P + 2u²P')`` at ``_TABLE_NODES + 1`` radii, exact (the
        bracketed solver), up to the farthest image corner or just inside the fold.
        Returns ``(nodes per unit radius, c0, c1, c2, c3)`` of each interval's cubic in the
        local coordinate, or None without a usable range.
        """
        corner = max(
            math.hypot((x - self.cx) / self.fx, (y - self.cy) / self.fy)
            for x in (0.0, float(self.width))
            for y in (0.0, float(self.height))
        )
        top = min(1.01 * corner, (1.0 - 1e-6) * self._radial_image)
        if not (math.isfinite(top) and top > 0):
            return None
        nodes = np.linspace(0.0, top, _TABLE_NODES + 1)
        with np.errstate(all="ignore"):
            u, p, dp, _ = self._radial_safeguarded(nodes, nodes)
            slope = 1.0 / (p + 2.0 * u * u * dp)
        if not (np.isfinite(u).all() and np.isfinite(slope).all()):
            return None
        step = top / _TABLE_NODES
        y0, y1 = u[:-1], u[1:]
        m0, m1 = slope[:-1] * step, slope[1:] * step
        c2 = 3.0 * (y1 - y0) - 2.0 * m0 - m1
        c3 = 2.0 * (y0 - y1) + m0 + m1
        return 1.0 / step, y0, m0, c2, c3

    @override
    @property
    def _edge_radius(self) -> float:
        """The fold's nearest image radius; without a fold, that of the backward axis."""
        if self.fold_radius < (math.pi if self.equidistant else PERSPECTIVE_LIMIT):
            return self._fold_image
        return self._radial_image if self.equidistant else math.inf

    def _radial_inverse(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        """``u`` with ``u P(u²) = r`` before the radial part's fold; ``u, P(u²), P'(u²)``, valid.

        For a radial model the inverse itself (``_radial_limit`` is its fold radius); for the
        others the first guess of the 2-D inversion.

        Newton's method over the whole array from ``r / P(r²)``; the points it leaves
        unconverged (near the fold) get the bracketed solver. A point is valid when its
        residual is within ``ROUND_TRIP_PIXELS`` and ``u`` inside the fold.
        """
        rc = self._radial_limit
        shape = r.shape
        r = r.ravel()
        ok = r < self._radial_image
        target = r if ok.all() else np.where(ok, r, 0.0)
        table = self._inverse_table if r.size >= TABLE_MIN else None
        if table is not None:  # one Newton step from the table's guess
            u = hermite(table, target)
            p, dp = self._radial(u * u)
            u -= (u * p - target) / (p + 2.0 * u * u * dp)
            np.clip(u, 0.0, rc, out=u)
            p, dp = self._radial(u * u)
            e = u * p - target
        else:
            p, _ = self._radial(target * target)
            with np.errstate(all="ignore"):
                u = np.clip(target / p, 0.0, rc)
            u[~np.isfinite(u)] = 0.0
            for it in range(NEWTON + 1):
                p, dp = self._radial(u * u)
                e = u * p - target
                if it == NEWTON or not (np.abs(e) > TOLERANCE * target).any():
                    break
                u -= e / (p + 2.0 * u * u * dp)
                np.clip(u, 0.0, rc, out=u)
        error = np.abs(e)
        stuck = np.flatnonzero(~(error <= TOLERANCE * target))
        if stuck.size:
            us, ps, dps, es = self._radial_safeguarded(target[stuck], u[stuck])
            u[stuck], p[stuck], dp[stuck], error[stuck] = us, ps, dps, np.abs(es)
        spread = np.abs(p + 2.0 * u * u * dp) * u  # as in _undistort.accepted
        limit = np.maximum(ROUND_TRIP_PIXELS / max(self.fx, self.fy), TOLERANCE * (target + spread))
        ok &= (error <= limit) & (spread <= CONDITION_LIMIT * target)
        ok &= u < rc
        return u.reshape(shape), p.reshape(shape), dp.reshape(shape), ok.reshape(shape)

    def _radial_safeguarded(self, target: Array, start: Array) -> tuple[Array, Array, Array, Array]:
        """Newton inside a shrinking bracket ``[lo, hi] ⊂ [0, fold]`` (bisection as needed).

        Returns ``u``, ``P(u²)``, ``P'(u²)`` and the residual; converged points leave the
        iteration (their bracket or their residual is at rounding level).
        """
        n = target.shape[0]
        out_u, out_e = np.empty(n), np.empty(n)
        idx = np.arange(n)
        lo, hi = np.zeros(n), np.full(n, self._radial_limit)
        u = np.where(np.isfinite(start), np.clip(start, 0.0, self._radial_limit), 0.5 * hi)
        for it in range(_SAFEGUARDED):
            p, dp = self._radial(u * u)
            e = u * p - target
            lo = np.where(e < 0, u, lo)
            hi = np.where(e > 0, u, hi)
            done = (np.abs(e) <= TOLERANCE * target) | (hi - lo <= 4 * _EPS * hi)
            done |= it == _SAFEGUARDED - 1
            if done.any():
                out_u[idx[done]], out_e[idx[done]] = u[done], e[done]
                keep = ~done
                idx, target, u, e, p, dp = (
                    idx[keep],
                    target[keep],
                    u[keep],
                    e[keep],
                    p[keep],
                    dp[keep],
                )
                lo, hi = lo[keep], hi[keep]
                if not idx.size:
                    break
            with np.errstate(all="ignore"):
                step = u - e / (p + 2.0 * u * u * dp)
            u = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
        p, dp = self._radial(out_u * out_u)
        return out_u, p, dp, out_e

    # -- the planes ---------------------------------------------------------------------------

    def _to_plane(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        """Undistorted point of (any length) rays and where it exists (0 where it does not)."""
        x, y, front, _ = self._to_plane_and_angle(sx, sy, sz)
        return x, y, front

    def _to_plane_and_angle(
        self, sx: Array, sy: Array, sz: Array
    ) -> tuple[Array, Array, BoolArray, tuple[Array, Array] | None]:
        """``_to_plane``, and on the equidistant plane the rays' ``(θ, ‖(sx, sy)‖)`` (else None).

        The pair is what ``_plane_differential`` computes when not given its ``angle``.
        """
        xp = namespace(sx, sy, sz)
        if not self.equidistant:
            front = sz > 0
            inv = 1.0 / xp.where(front, sz, 1.0)
            return sx * inv, sy * inv, front, None
        planar = norm2(sx, sy)
        theta = xp.atan2(planar, sz)
        norm = xp.sqrt(planar * planar + sz * sz)
        some = norm > 0
        k = ratio(theta, planar, 1.0 / xp.where(some, norm, 1.0))
        return k * sx, k * sy, (theta < math.pi) & some, (theta, planar)

    def _from_plane(self, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """Unit rays of undistorted points."""
        rx, ry, rz, _ = self._rays_and_angle(x, y)
        return rx, ry, rz

    def _rays_and_angle(
        self, x: Array, y: Array
    ) -> tuple[Array, Array, Array, tuple[Array, Array] | None]:
        """``_from_plane``, and on the equidistant plane the rays' ``(θ, sin θ)`` (else None)."""
        xp = namespace(x, y)
        if not self.equidistant:
            inv = 1.0 / xp.sqrt(1.0 + x * x + y * y)
            return x * inv, y * inv, inv, None
        theta = norm2(x, y)
        s, c = sin_cos(theta)
        k = ratio(s, theta, 1.0)
        return k * x, k * y, c, (theta, s)

    def _plane_differential(
        self,
        sx: Array,
        sy: Array,
        sz: Array,
        tx: Array,
        ty: Array,
        tz: Array,
        angle: tuple[Array, Array] | None = None,
    ) -> tuple[Array, Array]:
        """Derivative of the undistorted point of the unit ray ``s`` along ``t ⊥ s``.

        ``angle``: the rays' ``(θ, sin θ)`` when known (``_rays_and_angle``).
        """
        xp = namespace(sx, sy, sz, tx, ty, tz)
        if not self.equidistant:
            sz2 = sz * sz
            inv = 1.0 / xp.where(sz2 > 0, sz2, 1.0)
            return (tx * sz - sx * tz) * inv, (ty * sz - sy * tz) * inv
        if angle is None:
            s = norm2(sx, sy)
            theta = xp.atan2(s, sz)
        else:
            theta, s = angle
        g = x_over_sin(theta, s)
        k = sin_minus_x_cos(theta, s, sz) * tz
        return g * tx - k * sx, g * ty - k * sy

    # -- radial kernels (no tangential or prism term) -------------------------------------------

    @override
    def _scale(self, s: Array, c: Array) -> tuple[Array, BoolArray]:
        if not self.equidistant:
            u = s / c
            p, _ = self._radial(u * u)
            return p / c, (c > 0) & (u < self.fold_radius)
        theta = np.arctan2(s, c)
        p, _ = self._radial(theta * theta)
        return p * x_over_sin(theta, s), theta < self.fold_radius

    @override
    def _slope(self, s: Array, c: Array) -> tuple[Array, Array]:
        if not self.equidistant:
            u = s / c
            p, dp = self._radial(u * u)
            ic2 = 1.0 / (c * c)
            return p / c, (2.0 * dp * ic2 + p) * ic2
        theta = np.arctan2(s, c)
        p, dp = self._radial(theta * theta)
        q = x_over_sin(theta, s)
        return p * q, 2.0 * dp * q * q + p * sin_minus_x_cos(theta, s, c)

    @override
    def _lift(self, r: Array) -> tuple[Array, Array, Array, BoolArray]:
        u, p, dp, ok = self._radial_inverse(r)
        if not self.equidistant:
            ic2 = u * u
            ic2 += 1.0
            root = np.sqrt(ic2)
            h = 2.0 * dp
            h *= ic2
            h += p
            h *= ic2
            p *= root
            return 1.0 / root, p, h, ok
        s, c = sin_cos(u)
        q = x_over_sin(u, s)
        return c, p * q, 2.0 * dp * q * q + p * sin_minus_x_cos(u, s, c), ok

    # -- kernels --------------------------------------------------------------------------------

    @override
    def _project_c(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        """Pixels of rays; valid inside the fold's disc and within ``COORDINATE_LIMIT``.

        A pixel beyond ``COORDINATE_LIMIT`` is never unprojected, so its ray is not a
        valid projection either: a valid ray's pixel unprojects back to it (issue 26).
        Nor is one beyond the table of the fold circle's image (``Domain.outside``),
        which unprojection does not try: with strong tangential terms the disc's image
        can reach beyond its circle's (rays near 90° off the axis; ``tests/cameras/
        test_distortion_validity.py``).
        """
        if not self._plain:
            return self._project_any(sx, sy, sz)
        if self._terms.radial_only:
            px, py, valid = super()._project_c(sx, sy, sz)
            return px, py, valid & _addressable(px, py)
        shape, (sx, sy, sz) = vectors(sx, sy, sz)
        x, y, valid = self._to_plane(sx, sy, sz)
        rc = self.fold_radius
        valid &= x * x + y * y < rc * rc
        xd, yd, *_ = self._distort(x, y, jacobian=False)
        px, py = self.fx * xd + self.cx, self.fy * yd + self.cy
        valid &= _addressable(px, py)
        rd = np.sqrt(xd * xd + yd * yd)
        far = np.nonzero(valid & (rd >= self._fold_image))
        if far[0].size:  # unprojection's test of these (``_distortion_solve.undistort``)
            valid[far] = inside_fold_image(xd[far], yd[far], rd[far], self._domain.outside)
        return px.reshape(shape), py.reshape(shape), valid.reshape(shape)

    @override
    def _unproject_c(self, x: Array, y: Array) -> tuple[Array, Array, Array, BoolArray]:
        if not self._plain:
            mx = (x - self.cx) * (1.0 / self.fx)
            my = (y - self.cy) * (1.0 / self.fy)
            ux, uy, valid = undistort_any(self._terms, mx, my, self._domain)
            rx, ry, rz = self._from_plane(ux, uy)
            return rx, ry, rz, valid
        if self._terms.radial_only:
            return super()._unproject_c(x, y)
        shape, (x, y) = vectors(x, y)
        x, y = x.ravel(), y.ravel()
        n = x.shape[0]
        rays, valid = np.empty((3, n)), np.empty(n, dtype=bool)
        for i0, i1 in row_blocks(n, 1):  # blocks of points: the temporaries stay in cache
            mx = (x[i0:i1] - self.cx) * (1.0 / self.fx)
            my = (y[i0:i1] - self.cy) * (1.0 / self.fy)
            ux, uy, valid[i0:i1], _ = undistort(self, mx, my)
            rays[0, i0:i1], rays[1, i0:i1], rays[2, i0:i1] = self._from_plane(ux, uy)
        rx, ry, rz = (r.reshape(shape) for r in rays)
        return rx, ry, rz, valid.reshape(shape)

    @override
    def _differential_c(
        self, x: Array, y: Array, sx: Array, sy: Array, sz: Array, tx: Array, ty: Array, tz: Array
    ) -> tuple[Array, Array]:
        if self._plain and self._terms.radial_only:
            return super()._differential_c(x, y, sx, sy, sz, tx, ty, tz)
        if self._plain:
            shape, (sx, sy, sz, tx, ty, tz) = vectors(sx, sy, sz, tx, ty, tz)
        else:
            shape = ()
        ux, uy, _, angle = self._to_plane_and_angle(sx, sy, sz)
        dx, dy = self._plane_differential(sx, sy, sz, tx, ty, tz, angle)
        _, _, j11, j12, j21, j22 = self._distort(ux, uy, jacobian=True)
        px, py = self.fx * (j11 * dx + j12 * dy), self.fy * (j21 * dx + j22 * dy)
        if not self._plain:
            return px, py
        return px.reshape(shape), py.reshape(shape)

    @override
    def _pinhole_pixels(
        self, target: Camera, i0: int, i1: int, px: FloatArray, py: FloatArray
    ) -> BoolArray | None:
        """The undistortion maps' block (``_distortion_grid.pinhole_pixels``)."""
        return pinhole_pixels(self, target, i0, i1, px, py)

    def _opencv_table(
        self, cv2: Any, pinhole: Camera, i0: int, i1: int, px: FloatArray, py: FloatArray
    ) -> bool:
        """OpenCV's undistortion table of rows ``i0:i1`` of ``pinhole``, written into ``px, py``.

        False (the default): OpenCV has no table of this model. The models that have one
        call it with ``opencv_matrices`` (``_distortion_grid``).
        """
        return False

    # -- the generic route (docs/backends.md) ---------------------------------------------------

    def _project_any(self, sx: Array, sy: Array, sz: Array) -> tuple[Array, Array, BoolArray]:
        """``_project_c`` of a batch or of array parameters (the same validity)."""
        xp = namespace(sx, sy, sz)
        x, y, valid = self._to_plane(sx, sy, sz)
        rc = self._domain.fold
        valid = valid & (x * x + y * y < rc * rc)
        x, y = xp.where(valid, x, 0.0), xp.where(valid, y, 0.0)
        xd, yd, *_ = self._distort(x, y, jacobian=False)
        px, py = self.fx * xd + self.cx, self.fy * yd + self.cy
        valid = valid & _addressable(px, py)
        if not self._terms.radial_only:  # unprojection's table (``undistort_any``)
            valid = valid & inside_fold_image(xd, yd, norm2(xd, yd), self._domain.outside)
        return px, py, valid

    @functools.cached_property
    def _domain(self) -> Domain:
        """The inversion's per-camera domain, decided on the host (``_undistort``)."""
        return host_domain(self)

    @override
    def _fill_grid(
        self, up: FloatArray, latitude: FloatArray, valid: BoolArray
    ) -> NDArray[np.intp] | None:
        """The radial closed form, or the 2-D inversion (``_distortion_field.fill_grid``)."""
        if self._terms.radial_only:
            return super()._fill_grid(up, latitude, valid)
        return fill_grid(self, up, latitude, valid)


def _addressable(px: Array, py: Array) -> BoolArray:
    """Pixels within ``COORDINATE_LIMIT`` (the only ones ``unproject`` takes); NaN is not."""
    xp = namespace(px, py)
    out: BoolArray = (xp.abs(px) <= COORDINATE_LIMIT) & (xp.abs(py) <= COORDINATE_LIMIT)
    return out
