"""The least-squares problem: parameter vectors, pixel samples and residuals.

Parameter vector ``θ`` (the order of :attr:`Problem.names`)::

    roll, pitch            radians (unbounded; mapped back to pitch ∈ [−π/2, π/2])
    log_focal              natural log of the focal in pixels (or log_fx, log_fy)
    cx, cy                 pixels (only those estimated)
    xi                     unified model only, ≥ 0

Residuals, two per sampled pixel ``i`` with weight ``w_i``::

    √(2λ w_i) · ∠(u_obs, u_pred)       signed angle from the observed to the predicted up
    √(2(1−λ) w_i) · (φ_pred − φ_obs)   latitude difference

so that at ``λ = 0.5`` and unit weights a residual is the plain angle error in radians.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera, Equirectangular, Pinhole, UnifiedSpherical
from ..fields import ZENITH_TOLERANCE, _fill

F64 = NDArray[np.float64]

#: Models :func:`pfields.calibrate.calibrate` fits.
MODELS = ("pinhole", "unified", "equirectangular")

#: Residual given to a pixel the trial camera cannot see (a constant: no gradient).
INVISIBLE_RESIDUAL = math.pi

#: Smallest ``‖q × a‖`` used in the latitude derivative (the zenith pixel's kink).
_TINY = 1e-12


@dataclasses.dataclass(frozen=True)
class Samples:
    """The sampled pixels: positions, observations and residual weights."""

    xy: F64  # (N, 2) pixel positions
    up: F64  # (N, 2) observed unit up vectors
    latitude: F64  # (N,) observed latitudes, radians
    sqrt_up: F64  # (N,) √(2 λ w_i)
    sqrt_latitude: F64  # (N,) √(2 (1 − λ) w_i)
    weight: F64  # (N,) normalised pixel weights (mean 1)

    @property
    def count(self) -> int:
        """Number of sampled pixels."""
        return int(self.latitude.shape[0])


@dataclasses.dataclass(frozen=True)
class Problem:
    """What is estimated and what is held fixed."""

    model: str
    width: int
    height: int
    separate_focals: bool
    estimate_cx: bool
    estimate_cy: bool
    cx: float  # fixed value when not estimated
    cy: float

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in the order of ``θ``."""
        names = ["roll", "pitch"]
        names += ["log_fx", "log_fy"] if self.separate_focals else ["log_focal"]
        if self.estimate_cx:
            names.append("cx")
        if self.estimate_cy:
            names.append("cy")
        if self.model == "unified":
            names.append("xi")
        return tuple(names)

    @property
    def size(self) -> int:
        """Number of parameters."""
        return len(self.names)

    def bounds(self) -> tuple[F64, F64]:
        """Lower and upper bounds of ``θ`` (only ``xi ≥ 0`` is bounded)."""
        low = np.full(self.size, -np.inf)
        high = np.full(self.size, np.inf)
        if self.model == "unified":
            low[-1] = 0.0
        return low, high

    def raw(self, theta: F64) -> dict[str, float]:
        """``θ`` as named camera values, roll and pitch not normalised.

        Focals in pixels; angles as they stand, so that derivatives stay continuous;
        ``xi`` for the unified model.
        """
        out = {"roll": float(theta[0]), "pitch": float(theta[1]), "fx": math.exp(float(theta[2]))}
        k = 3
        if self.separate_focals:
            out["fy"] = math.exp(float(theta[3]))
            k = 4
        else:
            out["fy"] = out["fx"]
        out["cx"], out["cy"] = self.cx, self.cy
        if self.estimate_cx:
            out["cx"] = float(theta[k])
            k += 1
        if self.estimate_cy:
            out["cy"] = float(theta[k])
            k += 1
        if self.model == "unified":
            out["xi"] = max(0.0, float(theta[k]))
        return out

    def unpack(self, theta: F64) -> dict[str, float]:
        """``θ`` as named camera values (focals in pixels, angles normalised)."""
        out = self.raw(theta)
        out["roll"], out["pitch"] = normalise_angles(out["roll"], out["pitch"])
        return out

    def camera(self, theta: F64) -> Camera:
        """The camera of a parameter vector."""
        v = self.unpack(theta)
        w, h = self.width, self.height
        if self.model == "pinhole":
            return Pinhole(w, h, v["fx"], v["fy"], v["cx"], v["cy"], v["roll"], v["pitch"])
        if self.model == "unified":
            return UnifiedSpherical(
                w, h, v["fx"], v["fy"], v["cx"], v["cy"], v["xi"], v["roll"], v["pitch"]
            )
        return Equirectangular(w, h, v["fx"], v["fy"], v["cx"], v["cy"], v["roll"], v["pitch"])

    def pack(
        self,
        roll: float,
        pitch: float,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        xi: float = 0.0,
    ) -> F64:
        """The parameter vector of camera values (fixed values are ignored)."""
        theta = [roll, pitch, math.log(fx)]
        if self.separate_focals:
            theta.append(math.log(fy))
        else:
            theta[2] = 0.5 * (math.log(fx) + math.log(fy))
        if self.estimate_cx:
            theta.append(cx)
        if self.estimate_cy:
            theta.append(cy)
        if self.model == "unified":
            theta.append(xi)
        return np.array(theta, dtype=np.float64)

    def pack_camera(self, camera: Camera) -> F64:
        """The parameter vector of a camera (``xi = 0`` when the camera has none)."""
        xi = float(getattr(camera, "xi", 0.0))
        return self.pack(
            camera.roll,
            camera.pitch,
            float(camera.fx),  # type: ignore[attr-defined]
            float(camera.fy),  # type: ignore[attr-defined]
            float(camera.cx),  # type: ignore[attr-defined]
            float(camera.cy),  # type: ignore[attr-defined]
            xi,
        )


def normalise_angles(roll: float, pitch: float) -> tuple[float, float]:
    """Map any ``(roll, pitch)`` to the same world-up with pitch in ``[−π/2, π/2]``.

    ``a(r, p)`` is ``2π``-periodic in both and ``a(r + π, π − p) = a(r, p)``; roll is
    returned in ``(−π, π]``.
    """
    p = math.remainder(pitch, 2 * math.pi)  # (−π, π]
    r = roll
    if p > math.pi / 2:
        p, r = math.pi - p, r + math.pi
    elif p < -math.pi / 2:
        p, r = -math.pi - p, r + math.pi
    r = math.remainder(r, 2 * math.pi)
    if r == -math.pi:
        r = math.pi
    return r, p


def signed_angle(observed: F64, predicted: F64) -> F64:
    """Signed angle from observed to predicted 2-vectors ``(N, 2)``, in ``(−π, π]``."""
    cross = observed[:, 0] * predicted[:, 1] - observed[:, 1] * predicted[:, 0]
    dot = observed[:, 0] * predicted[:, 0] + observed[:, 1] * predicted[:, 1]
    out: F64 = np.arctan2(cross, dot)
    return out


# -- pinhole: residuals with the analytic Jacobian -------------------------------------------


def pinhole_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of a pinhole and, on request, their Jacobian ``(2N, P)``.

    Notes
    -----
    With ``q = (xn, yn, 1)``, ``xn = (x − cx)/fx``, ``yn = (y − cy)/fy`` and world up
    ``a``, the predicted up is ``u = (fx (ax − xn az), fy (ay − yn az))`` and the latitude
    ``φ = atan2(n, c)`` with ``n = q·a`` and ``c = ‖q × a‖``. For a parameter ``t``:
    ``∂ψ = (ux ∂uy − uy ∂ux) / ‖u‖²`` (ψ the angle of ``u``; the scale of ``u`` drops out)
    and ``∂φ = (∂n − n (q·∂q)/‖q‖²) / c``.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cx, cy = (v[k] for k in ("roll", "pitch", "fx", "fy", "cx", "cy"))
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    xn = (samples.xy[:, 0] - cx) / fx
    yn = (samples.xy[:, 1] - cy) / fy
    ux = fx * (ax - xn * az)
    uy = fy * (ay - yn * az)
    # q × a = (yn az − ay, ax − xn az, xn ay − yn ax) = (−uy/fy, ux/fx, xn ay − yn ax)
    c3 = xn * ay - yn * ax
    c = np.sqrt((uy / fy) ** 2 + (ux / fx) ** 2 + c3 * c3)
    n = xn * ax + yn * ay + az
    obs = samples.up
    cross = obs[:, 0] * uy - obs[:, 1] * ux
    dot = obs[:, 0] * ux + obs[:, 1] * uy
    e_up = np.arctan2(cross, dot)
    e_lat = np.arctan2(n, c) - samples.latitude
    residuals = np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])
    if not jacobian:
        return residuals, None

    m = samples.count
    jac = np.empty((2 * m, problem.size))
    u2 = ux * ux + uy * uy
    u2 = np.where(u2 > 0, u2, _TINY)
    q2 = xn * xn + yn * yn + 1.0
    cc = np.maximum(c, _TINY)
    zeros = np.zeros(m)

    def put(col: int, dux: Any, duy: Any, dn: Any, qdq: Any) -> None:
        jac[:m, col] = samples.sqrt_up * (ux * duy - uy * dux) / u2
        jac[m:, col] = samples.sqrt_latitude * (dn - n * qdq / q2) / cc

    # roll: ∂a = (−cr cp, sr cp, 0)
    dax, day = -cr * cp, sr * cp
    put(0, fx * dax, fy * day, xn * dax + yn * day, zeros)
    # pitch: ∂a = (sr sp, cr sp, cp)
    dax, day, daz = sr * sp, cr * sp, cp
    put(1, fx * (dax - xn * daz), fy * (day - yn * daz), xn * dax + yn * day + daz, zeros)
    # log focal(s): ∂xn/∂log fx = −xn, so ∂ux = fx ax, ∂n = −xn ax, q·∂q = −xn²
    if problem.separate_focals:
        put(2, fx * ax, zeros, -xn * ax, -xn * xn)
        put(3, zeros, fy * ay, -yn * ay, -yn * yn)
        col = 4
    else:
        put(2, fx * ax, fy * ay, -xn * ax - yn * ay, -xn * xn - yn * yn)
        col = 3
    # principal point: ∂xn/∂cx = −1/fx, so ∂ux = az, ∂n = −ax/fx, q·∂q = −xn/fx
    if problem.estimate_cx:
        put(col, np.full(m, az), zeros, np.full(m, -ax / fx), -xn / fx)
        col += 1
    if problem.estimate_cy:
        put(col, zeros, np.full(m, az), np.full(m, -ay / fy), -yn / fy)
    return residuals, jac


# -- unified: residuals with the analytic Jacobian -------------------------------------------


def _masked_residuals(
    samples: Samples, ux: F64, uy: F64, n: F64, c: F64, valid: NDArray[np.bool_]
) -> F64:
    """Weighted residuals from a predicted up ``(ux, uy)`` and latitude ``atan2(n, c)``.

    Pixels the camera cannot see get ``INVISIBLE_RESIDUAL``.
    """
    obs = samples.up
    with np.errstate(invalid="ignore"):
        e_up = np.where(
            valid,
            np.arctan2(obs[:, 0] * uy - obs[:, 1] * ux, obs[:, 0] * ux + obs[:, 1] * uy),
            INVISIBLE_RESIDUAL,
        )
        e_lat = np.where(valid, np.arctan2(n, c) - samples.latitude, INVISIBLE_RESIDUAL)
    out: F64 = np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])
    return out


def unified_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of a unified camera and, on request, their Jacobian ``(2N, P)``.

    Notes
    -----
    With ``m = ((x − cx)/fx, (y − cy)/fy)``, ``r² = ‖m‖²``, ``D = 1 + (1 − ξ²) r²`` and
    ``λ = (ξ + √D)/(1 + r²)``, the unit ray is ``s = (λ m, λ − ξ)`` and ``sz + ξ = λ``.
    The projection's derivative along ``t = a − n s`` (``n = s·a``) is ``λ`` times
    ``u = (fx (ax − mx w), fy (ay − my w))`` with ``w = az + ξ n`` (``ξ = 0``: the
    pinhole). ``φ = atan2(n, ‖s × a‖)``, so ``∂φ = ∂n / ‖s × a‖`` (``s`` stays unit), and
    ``∂ψ = (ux ∂uy − uy ∂ux)/‖u‖²``. Pixels outside the image circle (``D ≤ 0``) or at
    the zenith get the constant residual of :func:`generic_residuals` and zero gradient.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cx, cy, xi = (
        v[k] for k in ("roll", "pitch", "fx", "fy", "cx", "cy", "xi")
    )
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    mx = (samples.xy[:, 0] - cx) / fx
    my = (samples.xy[:, 1] - cy) / fy
    r2 = mx * mx + my * my
    disc = 1.0 + (1.0 - xi * xi) * r2
    inside = disc > 0
    sq = np.sqrt(np.where(inside, disc, 1.0))
    lam = (xi + sq) / (1.0 + r2)
    sx, sy, sz = lam * mx, lam * my, lam - xi
    n = sx * ax + sy * ay + sz * az
    cross_x = sy * az - sz * ay
    cross_y = sz * ax - sx * az
    cross_z = sx * ay - sy * ax
    c = np.sqrt(cross_x * cross_x + cross_y * cross_y + cross_z * cross_z)
    w = az + xi * n
    ux = fx * (ax - mx * w)
    uy = fy * (ay - my * w)
    u2 = ux * ux + uy * uy
    valid = inside & (c > ZENITH_TOLERANCE) & (u2 > 0)
    out = _masked_residuals(samples, ux, uy, n, c, valid)
    if not jacobian:
        return out, None

    m = samples.count
    jac = np.zeros((2 * m, problem.size))
    safe_u2 = np.where(valid, u2, 1.0)
    safe_c = np.where(valid, c, 1.0)
    zeros = np.zeros(m)
    one_r2 = 1.0 + r2

    def put(
        col: int, dmx: Any, dmy: Any, dxi: float, da: tuple[float, float, float], dfx: Any, dfy: Any
    ) -> None:
        dr2 = 2.0 * (mx * dmx + my * dmy)
        d_disc = -2.0 * xi * dxi * r2 + (1.0 - xi * xi) * dr2
        dlam = (dxi + d_disc / (2.0 * sq)) / one_r2 - lam * dr2 / one_r2
        dsx = dlam * mx + lam * dmx
        dsy = dlam * my + lam * dmy
        dsz = dlam - dxi
        dn = dsx * ax + dsy * ay + dsz * az + sx * da[0] + sy * da[1] + sz * da[2]
        dw = da[2] + dxi * n + xi * dn
        dux = dfx * (ax - mx * w) + fx * (da[0] - dmx * w - mx * dw)
        duy = dfy * (ay - my * w) + fy * (da[1] - dmy * w - my * dw)
        jac[:m, col] = np.where(valid, samples.sqrt_up * (ux * duy - uy * dux) / safe_u2, 0.0)
        jac[m:, col] = np.where(valid, samples.sqrt_latitude * dn / safe_c, 0.0)

    no_a = (0.0, 0.0, 0.0)
    put(0, zeros, zeros, 0.0, (-cr * cp, sr * cp, 0.0), 0.0, 0.0)
    put(1, zeros, zeros, 0.0, (sr * sp, cr * sp, cp), 0.0, 0.0)
    if problem.separate_focals:
        put(2, -mx, zeros, 0.0, no_a, fx, 0.0)
        put(3, zeros, -my, 0.0, no_a, 0.0, fy)
        col = 4
    else:
        put(2, -mx, -my, 0.0, no_a, fx, fy)
        col = 3
    if problem.estimate_cx:
        put(col, np.full(m, -1.0 / fx), zeros, 0.0, no_a, 0.0, 0.0)
        col += 1
    if problem.estimate_cy:
        put(col, zeros, np.full(m, -1.0 / fy), 0.0, no_a, 0.0, 0.0)
        col += 1
    put(col, zeros, zeros, 1.0, no_a, 0.0, 0.0)
    return out, jac


# -- equirectangular: residuals with the analytic Jacobian -------------------------------------


def equirectangular_residuals(
    problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
) -> tuple[F64, F64 | None]:
    """Residuals ``(2N,)`` of an equirectangular camera and, on request, the Jacobian.

    Notes
    -----
    With longitude ``λ = (x − cx)/fx`` and latitude ``θ = (cy − y)/fy`` of the camera
    frame, the ray is ``r = (cos θ sin λ, −sin θ, cos θ cos λ)``; the unit tangents
    ``e_λ = (cos λ, 0, −sin λ)`` and ``e_θ = ∂r/∂θ`` give the projection's derivative
    along ``t = a − n r`` as ``(fx (a·e_λ)/cos θ, −fy (a·e_θ))``, i.e. the up vector
    ``u ∝ (fx A, −fy cos θ B)`` with ``A = a·e_λ``, ``B = a·e_θ``; ``φ = atan2(n, ‖r × a‖)``
    with ``n = r·a`` and ``∂φ = ∂n / ‖r × a‖``. ``cx`` is never a parameter here.
    """
    v = problem.raw(theta)
    roll, pitch, fx, fy, cy = (v[k] for k in ("roll", "pitch", "fx", "fy", "cy"))
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    lon = (samples.xy[:, 0] - problem.cx) / fx
    lat_c = (cy - samples.xy[:, 1]) / fy
    sl, cl = np.sin(lon), np.cos(lon)
    st, ct = np.sin(lat_c), np.cos(lat_c)
    rx, ry, rz = ct * sl, -st, ct * cl
    n = rx * ax + ry * ay + rz * az
    cross_x = ry * az - rz * ay
    cross_y = rz * ax - rx * az
    cross_z = rx * ay - ry * ax
    c = np.sqrt(cross_x * cross_x + cross_y * cross_y + cross_z * cross_z)
    big_a = ax * cl - az * sl
    big_b = -ax * st * sl - ay * ct - az * st * cl
    ux = fx * big_a
    uy = -fy * ct * big_b
    u2 = ux * ux + uy * uy
    valid = (np.abs(lat_c) <= math.pi / 2) & (ct > 0) & (c > ZENITH_TOLERANCE) & (u2 > 0)
    out = _masked_residuals(samples, ux, uy, n, c, valid)
    if not jacobian:
        return out, None

    m = samples.count
    jac = np.zeros((2 * m, problem.size))
    safe_u2 = np.where(valid, u2, 1.0)
    safe_c = np.where(valid, c, 1.0)
    zeros = np.zeros(m)
    # partials of A, B, n with respect to λ and θ
    a_lon = -ax * sl - az * cl
    b_lon = -ax * st * cl + az * st * sl
    b_lat = -ax * ct * sl + ay * st - az * ct * cl
    n_lon = ct * (ax * cl - az * sl)
    n_lat = -st * (ax * sl + az * cl) - ay * ct

    def put(
        col: int, dlon: Any, dlat: Any, da: tuple[float, float, float], dfx: float, dfy: float
    ) -> None:
        d_a = da[0] * cl - da[2] * sl + a_lon * dlon
        d_b = -da[0] * st * sl - da[1] * ct - da[2] * st * cl + b_lat * dlat + b_lon * dlon
        dn = n_lon * dlon + n_lat * dlat + rx * da[0] + ry * da[1] + rz * da[2]
        dux = dfx * big_a + fx * d_a
        duy = -(dfy * ct * big_b - fy * st * dlat * big_b + fy * ct * d_b)
        jac[:m, col] = np.where(valid, samples.sqrt_up * (ux * duy - uy * dux) / safe_u2, 0.0)
        jac[m:, col] = np.where(valid, samples.sqrt_latitude * dn / safe_c, 0.0)

    no_a = (0.0, 0.0, 0.0)
    put(0, zeros, zeros, (-cr * cp, sr * cp, 0.0), 0.0, 0.0)
    put(1, zeros, zeros, (sr * sp, cr * sp, cp), 0.0, 0.0)
    # ∂λ/∂log fx = −λ, ∂θ/∂log fy = −θ, ∂θ/∂cy = 1/fy
    if problem.separate_focals:
        put(2, -lon, zeros, no_a, fx, 0.0)
        put(3, zeros, -lat_c, no_a, 0.0, fy)
        col = 4
    else:
        put(2, -lon, -lat_c, no_a, fx, fy)
        col = 3
    if problem.estimate_cy:
        put(col, zeros, np.full(m, 1.0 / fy), no_a, 0.0, 0.0)
    return out, jac


# -- any model: residuals from the camera kernels ---------------------------------------------


def predict(camera: Camera, xy: F64) -> tuple[F64, F64, NDArray[np.bool_]]:
    """Predicted up ``(N, 2)``, latitude ``(N,)`` and validity at pixels ``xy (N, 2)``."""
    n = xy.shape[0]
    up = np.empty((n, 2))
    latitude = np.empty(n)
    valid = np.empty(n, dtype=bool)
    _fill(camera, xy, "closed_form", up, latitude, valid)
    return up, latitude, valid


def generic_residuals(problem: Problem, samples: Samples, theta: F64) -> F64:
    """Residuals ``(2N,)`` of any model; pixels the camera cannot see get a constant."""
    camera = problem.camera(theta)
    up, latitude, valid = predict(camera, samples.xy)
    with np.errstate(invalid="ignore"):
        e_up = np.where(valid, signed_angle(samples.up, up), INVISIBLE_RESIDUAL)
        e_lat = np.where(valid, latitude - samples.latitude, INVISIBLE_RESIDUAL)
    return np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])


def residuals(problem: Problem, samples: Samples, theta: F64) -> F64:
    """Residuals of ``θ`` for the problem's model."""
    if problem.model == "pinhole":
        return pinhole_residuals(problem, samples, theta)[0]
    if problem.model == "unified":
        return unified_residuals(problem, samples, theta)[0]
    return equirectangular_residuals(problem, samples, theta)[0]


def robust_cost(values: F64, loss: str, scale: float) -> float:
    """``0.5 · C² · Σ ρ((r/C)²)``, scipy's cost for its named losses."""
    z = (values / scale) ** 2
    if loss == "linear":
        rho = z
    elif loss == "huber":
        rho = np.where(z <= 1, z, 2 * np.sqrt(z) - 1)
    elif loss == "soft_l1":
        rho = 2 * (np.sqrt(1 + z) - 1)
    elif loss == "cauchy":
        rho = np.log1p(z)
    else:  # arctan
        rho = np.arctan(z)
    return float(0.5 * scale * scale * np.sum(rho))
