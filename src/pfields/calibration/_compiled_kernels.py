"""The numba kernels of the calibration: import only through ``solver.KERNELS``.

Importing this module imports numba (``pip install "pfields[fast]"``). Two kernels, each
over a range ``(start, stop, ...)`` of its rows so that the two-thread runner
(``Kernels.run_rows``) can split them: ``pinhole_rows``' rows are samples,
``robust_rows``' are chunks of residuals, each chunk's sums in a slot of its own (so the
sums' order, and their bits, do not depend on the split):

- ``pinhole_rows``: the pinhole's residuals and, on request, their Jacobian rows — the
  NumPy route ``pinhole._block`` per sample, in one pass;
- ``robust_rows``: the robust loss's weights and its share of ``Jᵀ W J``, ``Jᵀ ψ`` and the
  cost — the NumPy route ``solver.robust_normal`` (``loss_weights`` and one product a
  block); the Cauchy cost of a noisy block as logarithms of products of ``1 + z``
  (``_cauchy_block``: within 3.1e-14 of the sum of ``log1p``);
- ``cell_rows``: the covariance's sums of the Jacobian and of the weighted Jacobian
  ``√ψ' J`` over ``block × block`` cells of every grid point, in one pass over ``J``
  (rows: rows of cells) — the NumPy route ``uncertainty._jacobian_cells`` (a weighted
  copy of ``J`` and two passes of block sums).

Those NumPy routes are the reference; ``tests/calibration/test_compiled_calibration.py``
holds the kernels equal to them (to rounding: ``atan2`` is
[`_numba`][pfields._numba]'s polynomial, within a few 1e-16 rad of NumPy's, and the sums
are taken in another order). The compilation options are ``_numba``'s.
"""

from __future__ import annotations

import math
from typing import Any

from .._numba import atan2_nonnegative_x, jit

__all__ = ["cell_rows", "pinhole_rows", "robust_rows"]

#: Loss codes of ``robust_rows`` (``solver._LOSS_CODES`` maps the names to them).
LINEAR, HUBER, SOFT_L1, CAUCHY, ARCTAN = 0, 1, 2, 3, 4
#: Residuals per block of ``robust_rows``' products (its rows of ``J`` stay in cache).
_BLOCK = 2048
#: A block's mean ``min(z, 1)`` from which its Cauchy cost is taken as logarithms of
#: products (``_cauchy_block``).
PRODUCT_MEAN = 1e-2
#: Residuals a product of ``1 + z`` takes, and the largest product used.
_GROUP = 8
_PRODUCT_MAX = 1e300
#: Smallest ``‖u‖²`` and ``‖q × a‖`` of the Jacobian (``pinhole._TINY``).
_TINY = 1e-12


def _angle(s: float, c: float) -> float:
    # atan2(s, c): the polynomial where c > 0, C's atan2 for the rest (signs, zeros, NaN)
    if c > 0.0:
        return atan2_nonnegative_x(s, c)  # type: ignore[no-any-return]
    return math.atan2(s, c)


def _pinhole(
    start: int,
    stop: int,
    x: Any,
    y: Any,
    ox: Any,
    oy: Any,
    latitude: Any,
    sqrt_up: Any,
    sqrt_latitude: Any,
    camera: Any,
    columns: Any,
    residuals: Any,
    jac_t: Any,
) -> None:
    # ``camera``: ax, ay, az, fx, fy, cx, cy and the world up's derivatives by roll
    # (dax, day) and pitch (dax, day, daz); ``columns``: the Jacobian's row of each of
    # log fx, log fy (−1: one focal), cx, cy (−1: held); jac_t of 0 rows: no Jacobian.
    # The formulas are ``pinhole._block``'s, per sample.
    ax, ay, az, fx, fy, cx, cy = (
        camera[0],
        camera[1],
        camera[2],
        camera[3],
        camera[4],
        camera[5],
        camera[6],
    )
    rdx, rdy, pdx, pdy, pdz = camera[7], camera[8], camera[9], camera[10], camera[11]
    rho = fy / fx
    m = latitude.shape[0]
    jacobian = jac_t.shape[0] > 0
    c_fx, c_fy, c_cx, c_cy = columns[0], columns[1], columns[2], columns[3]
    for i in range(start, stop):
        xn = (x[i] - cx) / fx
        yn = (y[i] - cy) / fy
        px = ax - xn * az
        py = ay - yn * az
        c3 = xn * ay - yn * ax
        c = math.sqrt(px * px + py * py + c3 * c3)
        n = xn * ax + yn * ay + az
        su, sl = sqrt_up[i], sqrt_latitude[i]
        across = rho * ox[i] * py - oy[i] * px
        along = rho * oy[i] * py + ox[i] * px
        residuals[i] = su * _angle_jit(across, along)
        residuals[m + i] = sl * (_angle_jit(n, c) - latitude[i])
        if not jacobian:
            continue
        ux, uy = fx * px, fy * py
        u2 = ux * ux + uy * uy
        if not u2 > 0.0:
            u2 = _TINY
        w_up = su / u2
        a_up, b_up = w_up * ux, w_up * uy
        q2 = xn * xn + yn * yn + 1.0
        el = sl / (_TINY if c < _TINY else c)  # NaN stays NaN, as np.maximum's
        lx, ly = el * xn, el * yn
        nq = el * n / q2
        jac_t[0, i] = (fy * rdy) * a_up - (fx * rdx) * b_up
        jac_t[0, m + i] = rdx * lx + rdy * ly
        jac_t[1, i] = (
            (fy * pdy) * a_up - (fx * pdx) * b_up - pdz * (fy * yn * a_up - fx * xn * b_up)
        )
        jac_t[1, m + i] = pdx * lx + pdy * ly + pdz * el
        if c_fy < 0:
            jac_t[c_fx, i] = (fy * ay) * a_up - (fx * ax) * b_up
            jac_t[c_fx, m + i] = -ax * lx - ay * ly + nq * (q2 - 1.0)
        else:
            jac_t[c_fx, i] = -(fx * ax) * b_up
            jac_t[c_fx, m + i] = -ax * lx + nq * (xn * xn)
            jac_t[c_fy, i] = (fy * ay) * a_up
            jac_t[c_fy, m + i] = -ay * ly + nq * (yn * yn)
        if c_cx >= 0:
            jac_t[c_cx, i] = -az * b_up
            jac_t[c_cx, m + i] = (-ax / fx) * el + nq * (xn / fx)
        if c_cy >= 0:
            jac_t[c_cy, i] = az * a_up
            jac_t[c_cy, m + i] = (-ay / fy) * el + nq * (yn / fy)


def _weights(z: float, loss: int) -> tuple[float, float, float]:
    # ρ(z), ρ'(z) and ρ' + 2zρ'' (``solver.loss_weights`` clips it at 0; NaN stays NaN)
    if loss == CAUCHY:
        d1 = 1.0 / (1.0 + z)
        return math.log1p(z), d1, (1.0 - z) * d1 * d1
    if loss == LINEAR:
        return z, 1.0, 1.0
    if loss == HUBER:
        if z <= 1.0:
            return z, 1.0, 1.0
        s = math.sqrt(z)
        return 2.0 * s - 1.0, 1.0 / s, 0.0
    if loss == SOFT_L1:
        t = 1.0 + z
        s = math.sqrt(t)
        d1 = 1.0 / s
        return 2.0 * (s - 1.0), d1, d1 + 2.0 * z * (-0.5 / (t * s))  # robust_rho's
    t = 1.0 + z * z  # arctan
    d1 = 1.0 / t
    return math.atan(z), d1, d1 + 2.0 * z * (-2.0 * z / (t * t))


def _cauchy_block(r_b: Any, inverse: float, g_b: Any, h_b: Any) -> float:
    # One block of Cauchy weights and Σ log(1 + z). Where the block's mean of min(z, 1)
    # is at least ``PRODUCT_MEAN`` (then Σ log(1 + z) ≥ ln 2 · PRODUCT_MEAN a residual),
    # the logarithm of products of ``1 + z`` in groups of ``_GROUP``: each product's
    # rounding (2·_GROUP − 1 roundings, ≤ 1.7e-15 relative) is ≤ 1.7e-15 absolute in its
    # logarithm, so the block's sum is within 1.7e-15 / (8 ln 2 · PRODUCT_MEAN) = 3.1e-14
    # of itself — one libm call a group instead of one a residual. Below it (near an
    # exact fit, where z ~ 1e-12 and the rounding of ``1 + z`` would be most of
    # ``log1p z``), ``log1p`` of each; so too for a group whose product is not below
    # ``_PRODUCT_MAX`` (overflow, inf, NaN).
    count = r_b.shape[0]
    zsum = 0.0
    for i in range(count):
        r = r_b[i] * inverse
        z = r * r
        zsum += z if z < 1.0 else 1.0
        g = 1.0 / (1.0 + z)
        g_b[i] = g
        h = (1.0 - z) * g * g
        h_b[i] = 0.0 if h < 0.0 else h  # clipped at 0 (NaN stays NaN)
    total = 0.0
    start = 0
    if zsum >= PRODUCT_MEAN * count:
        start = count - count % _GROUP
        for j in range(0, start, _GROUP):
            product = 1.0
            for i in range(j, j + _GROUP):
                r = r_b[i] * inverse
                product *= 1.0 + r * r
            if product < _PRODUCT_MAX:
                total += math.log(product)
            else:
                for i in range(j, j + _GROUP):
                    r = r_b[i] * inverse
                    total += math.log1p(r * r)
    for i in range(start, count):
        r = r_b[i] * inverse
        total += math.log1p(r * r)
    return total


def _robust(
    start: int,
    stop: int,
    residuals: Any,
    jac_t: Any,
    loss: int,
    scale: float,
    chunk: int,
    d1: Any,
    curvature: Any,
    both: Any,
    cost: Any,
) -> None:
    # Chunks start:stop of ``chunk`` residuals (a multiple of _BLOCK), chunk c the residuals
    # c·chunk … (c + 1)·chunk − 1: ``both[c]`` += [J_cᵀ W J_c | J_cᵀ ψ_c] (the upper
    # triangle of the first block, P × (P + 1)), ``cost[c]`` = Σ ρ of its residuals (not
    # yet times ½ C²); d1, curvature written. jac_t of 0 rows: the weights and the cost.
    m = residuals.shape[0]
    for c in range(start, stop):
        k0, k1 = c * chunk, min(m, (c + 1) * chunk)
        cost[c] = _robust_chunk_jit(k0, k1, residuals, jac_t, loss, scale, d1, curvature, both[c])


def _robust_chunk(
    start: int,
    stop: int,
    residuals: Any,
    jac_t: Any,
    loss: int,
    scale: float,
    d1: Any,
    curvature: Any,
    both: Any,
) -> float:
    # One chunk of ``_robust``: its sums into ``both`` (P × (P + 1)), its Σ ρ returned.
    size = jac_t.shape[0]
    inverse = 1.0 / scale
    total = 0.0
    for k0 in range(start, stop, _BLOCK):
        k1 = min(stop, k0 + _BLOCK)
        r_b, g_b, h_b = residuals[k0:k1], d1[k0:k1], curvature[k0:k1]
        if loss == CAUCHY:
            total += _cauchy_block_jit(r_b, inverse, g_b, h_b)
        else:
            for i in range(k1 - k0):  # from 0: no negative-index test, the loops vectorise
                r = r_b[i] * inverse
                rho, g, h = _weights_jit(r * r, loss)
                total += rho
                g_b[i] = g
                h_b[i] = 0.0 if h < 0.0 else h  # clipped at 0 (NaN stays NaN)
        for a in range(size):
            row_a = jac_t[a, k0:k1]
            for b in range(a, size):
                row_b = jac_t[b, k0:k1]
                s = 0.0
                for i in range(k1 - k0):
                    s += row_a[i] * h_b[i] * row_b[i]
                both[a, b] += s
            s = 0.0
            for i in range(k1 - k0):
                s += row_a[i] * g_b[i] * r_b[i]
            both[a, size] += s
    return total


def _cell_rows(
    start: int,
    stop: int,
    values: Any,
    root: Any,
    block: int,
    height: int,
    width: int,
    sums: Any,
    weighted: Any,
) -> None:
    # Rows start:stop of the cells. ``values`` (K, 2·H·W): channel c's grid point (r, col)
    # at c·H·W + r·W + col; ``root`` (2·H·W,): √ψ'; ``sums``, ``weighted`` (K, 2, R', C'),
    # zero on entry: each cell's Σ values and Σ values·root (the last cells of a row or
    # column may be partial).
    count = height * width
    cells = sums.shape[3]
    for cr in range(start, stop):
        r0, r1 = cr * block, min(height, (cr + 1) * block)
        for k in range(values.shape[0]):
            for c in range(2):
                for r in range(r0, r1):
                    row = c * count + r * width
                    for cc in range(cells):
                        c0, c1 = row + cc * block, row + min(width, (cc + 1) * block)
                        plain = 0.0
                        scaled = 0.0
                        for i in range(c0, c1):
                            v = values[k, i]
                            plain += v
                            scaled += v * root[i]
                        sums[k, c, cr, cc] += plain
                        weighted[k, c, cr, cc] += scaled


_angle_jit = jit(_angle)
_weights_jit = jit(_weights)
_cauchy_block_jit = jit(_cauchy_block)
_robust_chunk_jit = jit(_robust_chunk)
pinhole_rows = jit(_pinhole)
robust_rows = jit(_robust)
cell_rows = jit(_cell_rows)
