"""The distortion map of the distortion models, and its fold.

A [`Distortion`][pfields.cameras._distortion.Distortion] is the map from an undistorted
point ``m`` — on the perspective plane ``(sx, sy)/sz`` (Brown–Conrady) or on the
equidistant plane ``θ · e`` (the fisheye models) — to the distorted point

    D(m) = m P(|m|²) + T(m) + S(m)           (tangential and prism terms on m), or
    D(m) = y + T(y) + S(y),  y = m P(|m|²)   (``after_radial``: on the radial image y)

with the radial factor ``P(t) = (1 + a1 t + a2 t² + …)/(1 + b1 t + b2 t² + …)``, OpenCV's
tangential term ``T(m) = (2p1 xy + p2 (t + 2x²), p1 (t + 2y²) + 2p2 xy)`` and its thin-prism
term ``S(m) = (s1 t + s2 t², s3 t + s4 t²)`` (``t = |m|²``).

**The fold.** ``D`` is inverted on the disc ``|m| < fold_radius``, the largest disc on which
the Jacobian determinant of ``D`` stays positive (the distortion keeps its orientation and
is one-to-one there), capped at the plane's own limit (``θ < 89.99994°`` on the
perspective plane, ``θ < π`` on the equidistant one). For a purely radial ``D`` it is the
first positive root of ``d(u P(u²))/du`` or of the denominator, from the polynomial's roots
(exact) — or, before a pole of the rational factor, the radius where the map becomes too
steep to invert to a pixel's accuracy (``u D'(u) / D(u) = CONDITION_LIMIT``; the
unprojection refuses steeper points, so the projection must not image them); otherwise
the first zero of the determinant along 64 directions, refined around the worst one, with
the boundary checked to map to a star-shaped curve (a local diffeomorphism of a disc that
is one-to-one on its boundary is one-to-one).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray

from .._backend import detach, is_array
from ._base import Array

__all__ = ["CONDITION_LIMIT", "FOLD_DIRECTIONS", "PERSPECTIVE_LIMIT", "Distortion", "fold_radius"]

#: A valid point's ``‖∂D/∂u‖·‖u‖`` is at most this many times ``|D(u)|``: a steeper map
#: (next to a pole of the rational factor) lets the rounding of ``u`` move the pixel.
CONDITION_LIMIT = 1e4

#: Largest undistorted radius on the perspective plane (``θ = atan(1e6)``).
PERSPECTIVE_LIMIT = 1e6
#: Directions and radii of the polar grid on which a 2-D fold is searched.
FOLD_DIRECTIONS = 64
_FOLD_RADII = 128


def _trimmed(coefficients: tuple[Any, ...]) -> tuple[Any, ...]:
    """Coefficients without trailing zeros (a cheaper Horner scheme, the same polynomial).

    Numbers become floats; arrays (a batch's coefficients, ``docs/backends.md``) are kept
    as they are, zero or not: their gradients exist at zero too.
    """
    out = [c if is_array(c) else float(c) for c in coefficients]
    while out and not is_array(out[-1]) and out[-1] == 0.0:
        out.pop()
    return tuple(out)


def _horner(
    t: Array, coefficients: tuple[Any, ...], numbers: bool | None = None
) -> tuple[Array, Array]:
    """``1 + c1 t + c2 t² + …`` and its derivative in ``t``.

    In place on NumPy arrays with numbers for coefficients (the NumPy scalar path);
    otherwise without writing into any array (autograd records every operation).
    ``numbers``: whether every coefficient is a number, when the caller knows (a
    ``Distortion`` keeps it per polynomial); None: asked here.
    """
    n = len(coefficients)
    if n == 0:
        return t * 0.0 + 1.0, t * 0.0
    if numbers is None:
        numbers = not any(is_array(c) for c in coefficients)
    if not (numbers and isinstance(t, np.ndarray)):
        if n == 1:
            return coefficients[0] * t + 1.0, coefficients[0] + 0.0 * t
        value = coefficients[-1] * t + coefficients[-2]
        slope = (n * coefficients[-1]) * t + (n - 1) * coefficients[-2]
        for k in range(n - 3, -1, -1):
            value = value * t + coefficients[k]
            slope = slope * t + (k + 1) * coefficients[k]
        return value * t + 1.0, slope
    if n == 1:
        value = coefficients[0] * t
        value += 1.0
        return value, np.full_like(t, coefficients[0])
    value = coefficients[-1] * t
    value += coefficients[-2]
    slope = (n * coefficients[-1]) * t
    slope += (n - 1) * coefficients[-2]
    for k in range(n - 3, -1, -1):
        value *= t
        value += coefficients[k]
        slope *= t
        slope += (k + 1) * coefficients[k]
    value *= t
    value += 1.0
    return value, slope


def _horner_value(t: NDArray[Any], coefficients: tuple[float, ...]) -> NDArray[Any]:
    """``1 + c1 t + c2 t² + …`` of a NumPy array and numbers, in place (no derivative)."""
    if not coefficients:
        return np.ones_like(t)
    value: NDArray[Any] = coefficients[-1] * t
    for c in coefficients[-2::-1]:
        value += c
        value *= t
    value += 1.0
    return value


def _plus_times(a: Any, b: Any, t: Array) -> Any:
    """``a + b t``, or ``a`` when ``b`` is the number 0 (a term the map does not have)."""
    if not is_array(b) and b == 0.0:
        return a
    return a + b * t


@dataclasses.dataclass(frozen=True)
class Distortion:
    """The distortion map ``D`` of one camera (module docstring), a hashable value.

    Attributes
    ----------
    numerator, denominator : tuple of float
        ``a1, a2, …`` and ``b1, b2, …`` of the radial factor ``P``.
    p1, p2 : float
        Tangential coefficients.
    s : tuple of 4 float
        Thin-prism coefficients ``s1, s2, s3, s4``.
    after_radial : bool
        The tangential and prism terms act on the radially distorted point.
    """

    numerator: tuple[Any, ...]
    denominator: tuple[Any, ...] = ()
    p1: Any = 0.0
    p2: Any = 0.0
    s: tuple[Any, Any, Any, Any] = (0.0, 0.0, 0.0, 0.0)
    after_radial: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "numerator", _trimmed(self.numerator))
        object.__setattr__(self, "denominator", _trimmed(self.denominator))

    @functools.cached_property
    def radial_only(self) -> bool:
        """No tangential or prism term: the distortion is radially symmetric.

        A structural property: a coefficient that is an array (a batch's, or one that
        records gradients) is a term, whatever its value.
        """
        return all(not is_array(c) and c == 0.0 for c in (self.p1, self.p2, *self.s))

    def detached(self) -> Distortion:
        """The same map with every array coefficient cut from the autograd graph."""
        return self.with_coefficients(detach)

    def with_coefficients(self, change: Callable[[Any], Any]) -> Distortion:
        """The same form of map with ``change(c)`` for every coefficient ``c``."""
        s0, s1, s2, s3 = (change(c) for c in self.s)
        return Distortion(
            tuple(change(c) for c in self.numerator),
            tuple(change(c) for c in self.denominator),
            change(self.p1),
            change(self.p2),
            (s0, s1, s2, s3),
            self.after_radial,
        )

    @functools.cached_property
    def _numbers(self) -> tuple[bool, bool]:
        """Whether every coefficient of the numerator, of the denominator, is a number."""
        return (
            not any(is_array(c) for c in self.numerator),
            not any(is_array(c) for c in self.denominator),
        )

    @functools.cached_property
    def numeric(self) -> bool:
        """Every coefficient a number (no array: a plain camera's map)."""
        return not any(
            is_array(c) for c in (*self.numerator, *self.denominator, self.p1, self.p2, *self.s)
        )

    def radial_value(self, t: Array) -> Array:
        """``P(t)`` alone (``radial`` without the derivative)."""
        if not (self.numeric and isinstance(t, np.ndarray)):
            return self.radial(t)[0]
        num = _horner_value(t, self.numerator)
        if self.denominator:  # times the reciprocal, rounded as ``radial`` rounds
            num *= 1.0 / _horner_value(t, self.denominator)
        return num

    def radial(self, t: Array) -> tuple[Array, Array]:
        """``P(t)`` and ``dP/dt``."""
        numbers = self._numbers
        num, dnum = _horner(t, self.numerator, numbers[0])
        if not self.denominator:
            return num, dnum
        den, dden = _horner(t, self.denominator, numbers[1])
        inv = 1.0 / den
        p = num * inv
        return p, (dnum - p * dden) * inv

    def distort(
        self, x: Array, y: Array, *, jacobian: bool
    ) -> tuple[Array, Array, Array, Array, Array, Array]:
        """``D(x, y)`` and (if asked, else placeholders) its Jacobian ``j11, j12, j21, j22``."""
        t = x * x + y * y
        if jacobian:
            p, dp = self.radial(t)
        else:
            p, dp = self.radial_value(t), t
        if self.radial_only:
            xr, yr = x * p, y * p
            if not jacobian:
                return xr, yr, xr, xr, xr, xr
            k = 2.0 * dp
            kxy = k * x * y  # the Jacobian is symmetric
            return xr, yr, p + k * x * x, kxy, kxy, p + k * y * y
        # D = m (P + 2q) + t (Pv + S1 + t S2) with q = Pv·m, Pv = (p2, p1), S1 = (s1, s3),
        # S2 = (s2, s4): OpenCV's tangential and prism terms in vector form.
        p1, p2 = self.p1, self.p2
        s1, s2, s3, s4 = self.s
        base: Array | float = p
        if self.after_radial:  # the terms act on the radial image y = m P
            bx, by = x * p, y * p
            tb, base = bx * bx + by * by, 1.0
        else:
            bx, by, tb = x, y, t
        q2 = 2.0 * (p2 * bx + p1 * by)
        a = base + q2
        ex = _plus_times(p2 + s1, s2, tb)
        ey = _plus_times(p1 + s3, s4, tb)
        xd = bx * a + tb * ex
        yd = by * a + tb * ey
        if not jacobian:
            return xd, yd, xd, xd, xd, xd
        fx2 = 2.0 * _plus_times(ex, s2, tb)
        fy2 = 2.0 * _plus_times(ey, s4, tb)
        if not self.after_radial:
            u = 2.0 * (x * dp + p2)
            v = 2.0 * (y * dp + p1)
            return (xd, yd, a + x * (u + fx2), x * v + y * fx2, y * u + x * fy2, a + y * (v + fy2))
        # (∂D/∂y) · (∂y/∂m)
        f11 = a + bx * (2.0 * p2 + fx2)
        f12 = bx * (2.0 * p1) + by * fx2
        f21 = by * (2.0 * p2) + bx * fy2
        f22 = a + by * (2.0 * p1 + fy2)
        k = 2.0 * dp
        r11, r12, r22 = p + k * x * x, k * x * y, p + k * y * y
        return (
            xd,
            yd,
            f11 * r11 + f12 * r12,
            f11 * r12 + f12 * r22,
            f21 * r11 + f22 * r12,
            f21 * r12 + f22 * r22,
        )

    def distort_directional(self, x: Array, y: Array) -> tuple[Array, Array]:
        """The tangential and prism terms ``(T + S)(x, y)`` alone."""
        p1, p2 = self.p1, self.p2
        s1, s2, s3, s4 = self.s
        t = x * x + y * y
        xy = x * y
        dx = 2.0 * p1 * xy + p2 * (t + 2.0 * x * x) + (s1 + s2 * t) * t
        dy = p1 * (t + 2.0 * y * y) + 2.0 * p2 * xy + (s3 + s4 * t) * t
        return dx, dy

    def determinant(self, x: Array, y: Array) -> Array:
        """``det ∂D/∂m`` at ``(x, y)``."""
        _, _, j11, j12, j21, j22 = self.distort(x, y, jacobian=True)
        out: Array = j11 * j22 - j12 * j21
        return out

    def steepness_margin(self, x: Array, y: Array) -> Array:
        """``1 − ‖∂D/∂m‖∞·‖m‖∞ / (CONDITION_LIMIT·|D(m)|)``: positive where not too steep.

        The measure of ``_undistort.accepted``, whose unprojection refuses points where it
        is not positive (next to a pole of the radial factor).
        """
        xd, yd, j11, j12, j21, j22 = self.distort(x, y, jacobian=True)
        norm = np.maximum(np.abs(j11) + np.abs(j12), np.abs(j21) + np.abs(j22))
        spread = norm * np.maximum(np.abs(x), np.abs(y))
        out: Array = 1.0 - spread / (CONDITION_LIMIT * np.hypot(xd, yd))
        return out

    def coefficient_jacobian(
        self, x: Array, y: Array, dx: Array, dy: Array, slots: tuple[str, ...]
    ) -> dict[str, tuple[Array, Array, Array, Array]]:
        """Derivatives of ``D`` and of its directional derivative in the coefficients.

        For each coefficient ``c`` named in ``slots`` (``coefficient_slots``: ``"a1"``,
        ``"a2"``, … of the numerator, ``"b1"``, … of the denominator, ``"p1"``, ``"p2"``,
        ``"s1"`` … ``"s4"``; a slot the map has at zero is differentiated all the same):
        ``(gx, gy, hx, hy)`` with ``g = ∂D/∂c`` at ``m = (x, y)`` and
        ``h = ∂(J_D(m)·d)/∂c``, the coefficient's derivative of the derivative of ``D``
        along ``d = (dx, dy)`` — one pass for every coefficient (``D`` is polynomial or
        rational in each: closed forms, module docstring).

        Parameters
        ----------
        x, y : array
            Undistorted points (any shape).
        dx, dy : array
            A direction at each point (same shape).
        slots : tuple of str
            The coefficients wanted.

        Returns
        -------
        dict of str to (gx, gy, hx, hy)
            Arrays of the points' shape, plane units per unit of the coefficient.
        """
        unknown = sorted(set(slots) - set(self.coefficient_slots))
        if unknown:
            raise KeyError(f"unknown coefficients {unknown}; known: {self.coefficient_slots}")
        t = x * x + y * y
        td = 2.0 * (x * dx + y * dy)
        p, dp = self.radial(t)
        q, dq = _horner(t, self.denominator, self._numbers[1])
        inv_q = 1.0 / q
        if self.after_radial:  # the terms act on y = m P: b and its derivative along d
            bx, by = x * p, y * p
            ex, ey = p * dx + dp * td * x, p * dy + dp * td * y
        else:
            bx, by, ex, ey = x, y, dx, dy
        tb = bx * bx + by * by
        tbd = 2.0 * (bx * ex + by * ey)
        out: dict[str, tuple[Array, Array, Array, Array]] = {}
        for slot in slots:
            kind, power = slot[0], int(slot[1:])
            if kind in "ab":  # ∂P/∂c = π(t), its derivative π'(t)
                tk = t**power
                tk1 = power * t ** (power - 1)
                w = tk * inv_q
                w1 = (tk1 - w * dq) * inv_q
                if kind == "a":
                    pi, pi1 = w, w1
                else:
                    pi, pi1 = -p * w, -(dp * w + p * w1)
                gx, gy = x * pi, y * pi
                hx, hy = dx * pi + x * pi1 * td, dy * pi + y * pi1 * td
                if self.after_radial:  # through D(b): ∂D/∂c = F(b)·∂b/∂c
                    fx, fy = self._terms_along(bx, by, tb, gx, gy)
                    sx, sy = self._terms_second(bx, by, tb, ex, ey, gx, gy)
                    gfx, gfy = self._terms_along(bx, by, tb, hx, hy)
                    hx, hy = hx + gfx + sx, hy + gfy + sy
                    gx, gy = gx + fx, gy + fy
                out[slot] = (gx, gy, hx, hy)
                continue
            xy2 = 2.0 * bx * by
            cross = 2.0 * (ex * by + bx * ey)
            zero = 0.0 * t
            if slot == "p1":
                out[slot] = (xy2, tb + 2.0 * by * by, cross, tbd + 4.0 * by * ey)
            elif slot == "p2":
                out[slot] = (tb + 2.0 * bx * bx, xy2, tbd + 4.0 * bx * ex, cross)
            else:  # s1, s3: t; s2, s4: t² — on x (s1, s2) or on y (s3, s4)
                value, slope = (tb, tbd) if power in (1, 3) else (tb * tb, 2.0 * tb * tbd)
                pair = (value, zero, slope, zero) if power < 3 else (zero, value, zero, slope)
                out[slot] = pair
        return out

    def _terms_along(self, bx: Array, by: Array, tb: Array, vx: Array, vy: Array) -> Any:
        """``∂(T + S)/∂b · v``: the tangential and prism terms' derivative along ``v``."""
        p1, p2 = self.p1, self.p2
        s1, s2, s3, s4 = self.s
        bv = bx * vx + by * vy
        cross = vx * by + bx * vy
        return (
            2.0 * p1 * cross + p2 * (2.0 * bv + 4.0 * bx * vx) + (2.0 * s1 + 4.0 * s2 * tb) * bv,
            p1 * (2.0 * bv + 4.0 * by * vy) + 2.0 * p2 * cross + (2.0 * s3 + 4.0 * s4 * tb) * bv,
        )

    def _terms_second(
        self, bx: Array, by: Array, tb: Array, ex: Array, ey: Array, vx: Array, vy: Array
    ) -> Any:
        """``∂²(T + S)/∂b² [e, v]``: the terms' second derivative along ``e`` and ``v``."""
        p1, p2 = self.p1, self.p2
        s1, s2, s3, s4 = self.s
        ev = ex * vx + ey * vy
        cross = ex * vy + ey * vx
        quad = 8.0 * (bx * ex + by * ey) * (bx * vx + by * vy) + 4.0 * tb * ev
        return (
            2.0 * p1 * cross + p2 * (2.0 * ev + 4.0 * ex * vx) + 2.0 * s1 * ev + s2 * quad,
            p1 * (2.0 * ev + 4.0 * ey * vy) + 2.0 * p2 * cross + 2.0 * s3 * ev + s4 * quad,
        )

    #: The coefficients by slot (``coefficient_jacobian``): ``a1 …`` of the radial
    #: numerator, ``b1 …`` of its denominator, the tangential ``p1, p2``, the prism ``s1 … s4``.
    coefficient_slots: ClassVar[tuple[str, ...]] = (
        *(f"a{i}" for i in range(1, 9)),
        *(f"b{i}" for i in range(1, 9)),
        "p1",
        "p2",
        "s1",
        "s2",
        "s3",
        "s4",
    )


@functools.lru_cache(maxsize=256)
def fold_radius(distortion: Distortion, equidistant: bool) -> float:
    """Radius of the disc of the undistorted plane on which ``distortion`` is inverted.

    The first fold of the distortion (module docstring), at most ``π`` on the
    equidistant plane and ``PERSPECTIVE_LIMIT`` on the perspective one. Cached: it
    depends on the distortion only.
    """
    limit = math.pi if equidistant else PERSPECTIVE_LIMIT
    with np.errstate(all="ignore"):
        radial = min(limit, _radial_fold(distortion, limit))
        if distortion.radial_only:
            return radial
        return _planar_fold(distortion, radial, equidistant)


def _radial_fold(distortion: Distortion, limit: float) -> float:
    """First ``u ∈ (0, limit]`` where ``u P(u²)`` folds, has a pole or is too steep (else inf).

    Too steep: ``u D'(u)/D(u) = CONDITION_LIMIT``, i.e. ``q = CONDITION_LIMIT·N·D`` with
    ``q`` below (``D'(u) = q/D²``); before the first fold that happens only next to a pole.
    """
    n = np.array([1.0, *distortion.numerator])
    d = np.array([1.0, *distortion.denominator])
    t_coef = np.array([0.0, 2.0])
    # d/du [u N(u²)/D(u²)] ∝ (N + 2t N') D − 2t N D'   (t = u²)
    # NumPy 2.4's stubs type these calls as never returning: the arithmetic is untyped.
    poly: Any = npoly
    q: Array = np.asarray(
        poly.polysub(
            poly.polymul(poly.polyadd(n, poly.polymul(t_coef, poly.polyder(n))), d),
            poly.polymul(poly.polymul(t_coef, n), poly.polyder(d)),
        ),
        dtype=np.float64,
    )
    steep = poly.polysub(q, CONDITION_LIMIT * poly.polymul(n, d))
    t = min(
        _first_positive_root(q, limit**2),
        _first_positive_root(d, limit**2),
        _first_positive_root(np.asarray(steep, dtype=np.float64), limit**2),
    )
    return math.sqrt(t) if math.isfinite(t) else math.inf


def _planar_fold(distortion: Distortion, radial: float, equidistant: bool) -> float:
    """The largest disc (radius ≤ ``radial``) on which ``det ∂D/∂m > 0`` (and not too steep).

    Too steep (only next to a pole of the radial factor): ``‖∂D/∂m‖·‖m‖`` beyond
    ``CONDITION_LIMIT·|D|`` (``steepness_margin``), which unprojection refuses.
    """
    margins: list[Callable[[Array, Array], Array]] = [distortion.determinant]
    limit = math.pi if equidistant else PERSPECTIVE_LIMIT
    if math.isfinite(_first_positive_root(np.array([1.0, *distortion.denominator]), limit**2)):
        margins.append(distortion.steepness_margin)
    return min(_planar_fold_of(distortion, margin, radial, equidistant) for margin in margins)


def _planar_fold_of(
    distortion: Distortion,
    margin: Callable[[Array, Array], Array],
    radial: float,
    equidistant: bool,
) -> float:
    """The largest disc (radius ≤ ``radial``) on which ``margin > 0``, star-shaped image."""
    if equidistant:
        radii = radial * np.arange(1, _FOLD_RADII + 1) / _FOLD_RADII
    else:
        radii = np.tan(math.atan(radial) * np.arange(1, _FOLD_RADII + 1) / _FOLD_RADII)
        radii[-1] = radial
    phi = np.linspace(0.0, 2 * math.pi, FOLD_DIRECTIONS, endpoint=False)
    first = _first_fold(margin, phi, radii)
    k = int(np.argmin(first))
    step = 2 * math.pi / FOLD_DIRECTIONS
    best, centre = float(first[k]), float(phi[k])
    for _ in range(5):  # zoom in on the worst direction
        around = centre + np.linspace(-step, step, 17)
        found = _first_fold(margin, around, radii)
        j = int(np.argmin(found))
        best, centre = min(best, float(found[j])), float(around[j])
        step /= 8
    rc = best * (1.0 - 1e-7)
    for _ in range(60):  # one-to-one on the boundary: a star-shaped image
        if _star_shaped(distortion, rc):
            break
        rc *= 0.5
    return rc


def _first_fold(margin: Callable[[Array, Array], Array], phi: Array, radii: Array) -> Array:
    """Per direction ``phi``, the first radius where ``margin`` reaches 0 (else the last)."""
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    det = margin(c * radii, s * radii)
    bad = ~(det > 0)
    out = np.full(phi.shape, radii[-1])
    rows = np.flatnonzero(bad.any(axis=1))
    if not rows.size:
        return out
    j = np.argmax(bad[rows], axis=1)
    hi = radii[j]
    lo = np.where(j > 0, radii[np.maximum(j - 1, 0)], 0.0)
    cr, sr = c[rows, 0], s[rows, 0]
    f_lo = margin(cr * lo, sr * lo)
    f_hi = det[rows, j]
    f_hi = np.where(np.isfinite(f_hi), f_hi, -1.0)
    side = np.zeros(lo.shape, dtype=np.int8)  # the end moved last: +1 lo, −1 hi
    for _ in range(100):  # Illinois (false position), keeping f(lo) > 0 ≥ f(hi)
        if not (hi - lo > 1e-12 * hi).any():
            break
        mid = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        mid = np.where((mid > lo) & (mid < hi), mid, 0.5 * (lo + hi))
        f_mid = margin(cr * mid, sr * mid)
        positive = f_mid > 0
        # the end that stays a second time in a row has its value halved
        f_hi = np.where(positive & (side == 1), 0.5 * f_hi, f_hi)
        f_lo = np.where(~positive & (side == -1), 0.5 * f_lo, f_lo)
        side = np.where(positive, 1, -1).astype(np.int8)
        f_lo = np.where(positive, f_mid, f_lo)
        f_hi = np.where(positive, f_hi, f_mid)
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
        # a zero at rounding level (|det| ~ 1 at the centre): the root is found
        found = np.abs(f_mid) < 1e-14
        lo = np.where(found, mid, lo)
        hi = np.where(found, mid, hi)
    out[rows] = lo
    return out


def _star_shaped(distortion: Distortion, radius: float) -> bool:
    """The circle of ``radius`` maps to a curve whose angle increases monotonically."""
    phi = np.linspace(0.0, 2 * math.pi, 4 * FOLD_DIRECTIONS, endpoint=False)
    x, y, *_ = distortion.distort(radius * np.cos(phi), radius * np.sin(phi), jacobian=False)
    angle = np.unwrap(np.arctan2(y, x))
    turn = np.diff(angle, append=angle[0] + 2 * math.pi)
    return bool((turn > 0).all())


def _first_positive_root(coefficients: Array, t_max: float) -> float:
    """Smallest real root in ``(0, t_max]`` of a polynomial (coefficients low to high), or inf.

    The companion matrix resolves a root only to rounding of the largest root's scale, so
    the roots are found at three scales of ``t`` (``τ = t / s`` for ``s = 1, √t_max,
    t_max``, the coefficients scaled to a largest one of 1 and the terms below rounding
    dropped: a leading coefficient of ``1e-313`` put infinities in the companion matrix).
    At ``t_max = 1e12`` alone, ``1 − 0.6 t + 9.5e-19 t²`` (``k1 = −0.2`` with a ``k2`` at
    rounding level) lost its root ``t = 5/3`` in the noise of the one near ``6e17``. Every
    candidate is polished by Newton's method on the polynomial and kept when it is a root
    to ``1e-9`` of the polynomial's terms there.
    """
    coef = np.asarray(coefficients, dtype=np.float64)
    if not np.isfinite(coef).all():
        return math.inf
    best = math.inf
    for scale in sorted({1.0, math.sqrt(t_max), t_max}):
        for tau in _scaled_real_roots(coef, scale):
            t = _polished_root(coef, tau * scale)
            if 0.0 < t <= t_max and t < best:
                best = t
    return best


def _scaled_real_roots(coef: Array, scale: float) -> list[float]:
    """Real roots ``τ`` of the polynomial in ``τ = t / scale`` (real to 1e-9 of ``max(1, |τ|)``)."""
    c = coef * scale ** np.arange(coef.size)
    largest = float(np.abs(c).max(initial=0.0))
    if not (math.isfinite(largest) and largest > 0):
        return []
    c = npoly.polytrim(c / largest, tol=c.size * np.finfo(np.float64).eps)
    if c.size < 2:
        return []
    roots = npoly.polyroots(c)
    real = roots.real[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))]
    return [float(r) for r in real if r > 0]


def _polished_root(coef: Array, t: float) -> float:
    """``t`` after Newton steps on the polynomial, or NaN if it is not a root there."""
    slope_coef = npoly.polyder(coef)
    for _ in range(5):
        value, slope = float(npoly.polyval(t, coef)), float(npoly.polyval(t, slope_coef))
        if slope == 0 or not math.isfinite(value / slope):
            break
        step = value / slope
        if not abs(step) < 0.5 * abs(t):
            break
        t -= step
        if abs(step) <= 1e-15 * abs(t):
            break
    terms = float(np.abs(coef * t ** np.arange(coef.size)).sum())
    value = float(npoly.polyval(t, coef))
    return t if math.isfinite(terms) and abs(value) <= 1e-9 * terms else math.nan
