"""Calibration of the pinhole: closed-form residuals, analytic Jacobian, closed-form starts."""

from __future__ import annotations

import math

import numpy as np

from ..cameras import Pinhole
from . import solver
from .base import ModelCalibration, focal_index
from .initial import pinhole_candidates
from .problem import F64, Problem, Samples

__all__ = ["PinholeCalibration", "pinhole_residuals"]

#: Smallest ``‖q × a‖`` used in the latitude derivative (the zenith pixel's kink).
_TINY = 1e-12


#: Samples per block of the residual kernel: its ~20 per-sample temporaries stay in the
#: core's cache (whole-length temporaries of 10⁵ samples went to memory and back).
_BLOCK = 8192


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
    and ``∂φ = (∂n − n (q·∂q)/‖q‖²) / c``. Computed in blocks of ``_BLOCK`` samples (the
    same numbers as one pass over all of them: every operation is per sample). From
    ``solver.MIN_SAMPLES`` samples on, the compiled kernel ``pinhole_rows`` when numba is
    installed (the same formulas per sample; equal to this route to rounding).
    """
    v = problem.raw(theta)
    camera = tuple(float(v[k]) for k in ("roll", "pitch", "fx", "fy", "cx", "cy"))
    m = samples.count
    residuals = np.empty(2 * m)
    jac_t = np.empty((problem.size, 2 * m)) if jacobian else None  # rows: one parameter each
    if m >= solver.MIN_SAMPLES and _compiled(problem, samples, camera, residuals, jac_t):
        return residuals, None if jac_t is None else jac_t.T
    with np.errstate(divide="ignore", invalid="ignore"):  # s / 0 in ``_angle``: atan2's
        for k0 in range(0, m, _BLOCK):
            _block(problem, samples, camera, k0, min(m, k0 + _BLOCK), residuals, jac_t)
    return residuals, None if jac_t is None else jac_t.T


def _compiled(
    problem: Problem,
    samples: Samples,
    camera: tuple[float, ...],
    residuals: F64,
    jac_t: F64 | None,
) -> bool:
    """``pinhole_rows`` into ``residuals`` and ``jac_t``; False when it did not run."""
    roll, pitch, fx, fy, cx, cy = camera
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    # a, then ∂a/∂roll = (−cr cp, sr cp, 0) and ∂a/∂pitch = (sr sp, cr sp, cp) (``_block``)
    values = [-sr * cp, -cr * cp, sp, fx, fy, cx, cy, -cr * cp, sr * cp, sr * sp, cr * sp, cp]
    col = 2
    columns = [col, -1, -1, -1]  # rows of log fx, log fy, cx, cy in the Jacobian (−1: none)
    if problem.separate_focals:
        col += 1
        columns[1] = col
    for k, estimated in ((2, problem.estimate_cx), (3, problem.estimate_cy)):
        if estimated:
            col += 1
            columns[k] = col
    return solver.KERNELS.run_rows(
        "pinhole_rows",
        samples.count,
        samples.x,
        samples.y,
        samples.up_x,
        samples.up_y,
        samples.latitude,
        samples.sqrt_up,
        samples.sqrt_latitude,
        np.array(values),
        np.array(columns, dtype=np.intp),
        residuals,
        np.empty((0, 0)) if jac_t is None else jac_t,
    )


def _block(
    problem: Problem,
    samples: Samples,
    camera: tuple[float, ...],
    k0: int,
    k1: int,
    residuals: F64,
    jac_t: F64 | None,
) -> None:
    """Residuals (and Jacobian rows) of samples ``k0:k1`` into their slices.

    ``camera``: roll, pitch (radians), fx, fy, cx, cy (pixels). With ``p = u / fx``
    (``px = ax − xn az``, ``py = (ay − yn az)``, ``u = (fx px, fy py)``) and ``ρ = fy/fx``,
    the up residual is ``atan2(ρ ox py − oy px, ox px + ρ oy py)`` (both arguments of
    ``atan2`` divided by ``fx > 0``): fewer passes than with ``u`` itself.
    """
    roll, pitch, fx, fy, cx, cy = camera
    rho = fy / fx
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    ax, ay, az = -sr * cp, -cr * cp, sp
    m = samples.count
    xn = samples.x[k0:k1] - cx
    xn /= fx
    yn = samples.y[k0:k1] - cy
    yn /= fy
    px = xn * az
    np.subtract(ax, px, out=px)
    py = yn * az
    np.subtract(ay, py, out=py)
    # q × a = (yn az − ay, ax − xn az, xn ay − yn ax) = (−py, px, c3)
    c3 = xn * ay
    c3 -= yn * ax
    c = px * px
    c += py * py
    c += c3 * c3
    np.sqrt(c, out=c)
    n = xn * ax
    n += yn * ay
    n += az
    ox, oy = samples.up_x[k0:k1], samples.up_y[k0:k1]
    sqrt_up, sqrt_latitude = samples.sqrt_up[k0:k1], samples.sqrt_latitude[k0:k1]
    res_up, res_lat = residuals[k0:k1], residuals[m + k0 : m + k1]
    across, along = ox * py, oy * py
    if rho != 1.0:
        across *= rho
        along *= rho
    across -= oy * px
    along += ox * px
    _angle(across, along, res_up)
    res_up *= sqrt_up
    _angle(n, c, res_lat)
    res_lat -= samples.latitude[k0:k1]
    res_lat *= sqrt_latitude
    if jac_t is None:
        return
    # Every column is a combination of a few per-sample arrays (docstring's ∂ψ and ∂φ):
    # up: col = A ∂uy − B ∂ux with A = w ux/‖u‖², B = w uy/‖u‖²;
    # latitude: col = L ∂n − Nq (q·∂q) with L = w/c, Nq = L n/‖q‖².
    ux, uy = fx * px, fy * py
    u2 = ux * ux + uy * uy
    u2 = np.where(u2 > 0, u2, _TINY)
    w_up = sqrt_up / u2
    a_up, b_up = w_up * ux, w_up * uy
    q2 = xn * xn + yn * yn + 1.0
    el = sqrt_latitude / np.maximum(c, _TINY)
    lx, ly = el * xn, el * yn
    nq = el * n / q2
    up, lat = jac_t[:, k0:k1], jac_t[:, m + k0 : m + k1]
    # roll: ∂a = (−cr cp, sr cp, 0)
    dax, day = -cr * cp, sr * cp
    up[0] = (fy * day) * a_up - (fx * dax) * b_up
    lat[0] = dax * lx + day * ly
    # pitch: ∂a = (sr sp, cr sp, cp)
    dax, day, daz = sr * sp, cr * sp, cp
    up[1] = (fy * day) * a_up - (fx * dax) * b_up - daz * (fy * yn * a_up - fx * xn * b_up)
    lat[1] = dax * lx + day * ly + daz * el
    # log focal(s): ∂xn/∂log fx = −xn, so ∂ux = fx ax, ∂n = −xn ax, q·∂q = −xn²
    if problem.separate_focals:
        up[2] = -(fx * ax) * b_up
        lat[2] = -ax * lx + nq * (xn * xn)
        up[3] = (fy * ay) * a_up
        lat[3] = -ay * ly + nq * (yn * yn)
        col = 4
    else:
        up[2] = (fy * ay) * a_up - (fx * ax) * b_up
        lat[2] = -ax * lx - ay * ly + nq * (q2 - 1.0)
        col = 3
    # principal point: ∂xn/∂cx = −1/fx, so ∂ux = az, ∂n = −ax/fx, q·∂q = −xn/fx
    if problem.estimate_cx:
        up[col] = -az * b_up
        lat[col] = (-ax / fx) * el + nq * (xn / fx)
        col += 1
    if problem.estimate_cy:
        up[col] = az * a_up
        lat[col] = (-ay / fy) * el + nq * (yn / fy)


def _angle(s: F64, c: F64, out: F64) -> None:
    """``atan2(s, c)`` into ``out``: ``atan(s / c)`` where ``c > 0``, ``atan2`` elsewhere.

    NumPy's float64 ``arctan`` is about half the price of its ``arctan2`` on machines
    without AVX-512 (both libm calls); for ``c > 0`` the two agree to an ulp or two. The
    other samples (an up residual beyond 90°, the zenith pixel) are few: ``atan2`` itself,
    with its signs and zeros. The caller silences the division's warnings (``c = 0``).
    """
    np.divide(s, c, out=out)
    np.arctan(out, out=out)
    other = np.flatnonzero(~(c > 0))  # NaN included: atan2 gives its NaN
    if other.size:
        out[other] = np.arctan2(s[other], c[other])


class PinholeCalibration(ModelCalibration):
    """The pinhole: closed-form residuals and starts.

    ``pinhole_residuals`` and the starts of
    ``pinhole_candidates`` (latitude conic, vanishing
    point, the paper's heuristic).
    """

    model = Pinhole
    analytic = True
    solves = 1

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """Closed-form residuals and analytic Jacobian (``pinhole_residuals``)."""
        return pinhole_residuals(problem, samples, theta, jacobian=jacobian)

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """The closed-form starts of ``pinhole_candidates``."""
        return pinhole_candidates(problem, samples)

    def vfov_gradient(self, problem: Problem, theta: F64) -> F64:
        """``vfov = 2 atan(H / (2 fy))``: ``∂vfov/∂log fy = −2t / (1 + t²)``, ``t = H/(2 fy)``."""
        grad = np.zeros(problem.size)
        t = problem.height / (2.0 * problem.unpack(theta)["fy"])
        grad[focal_index(problem)] = -2.0 * t / (1.0 + t * t)
        return grad
