"""The field of the distortion models with tangential or prism terms: the NumPy grid path.

[`fill_grid`][pfields.cameras._distortion_field.fill_grid] is the ``_fill_grid`` of a plain
[`DistortionLens`][pfields.cameras._distortion_lens.DistortionLens] whose distortion is not
radially symmetric (issue 24). Every pixel needs its own 2-D inverse ``D(u) = m``; it starts
from [`coarse_guess`][pfields.cameras._distortion_field.coarse_guess], the cubic
interpolation of exact inverses on every ``COARSE``-th pixel, one Newton step from
convergence.

**float64** (``field64``): Newton's method from that guess to rounding
(``_distortion_solve.undistort``, the unprojection's iteration and validity), then the
ray, the latitude ``asin(a·s)`` and the up vector ``(fx, fy)·∂D/∂u·du`` with ``du`` the
plane's derivative toward the zenith (Newton's last Jacobian).

**float32** (``_fill_float32``, where the guesses exist: nodes at most ``COARSE_SPAN``
focal lengths apart; else the float64 path, stored in float32 — as for a pixel aspect
beyond ``MAX_ASPECT``): per pixel one Newton step in float32 from the guess
(``D`` and ``∂D/∂u`` at the guess, the step ``(∂D/∂u)⁻¹ (D − m)``), that Jacobian reused
for the up vector, and the tail in float32 in forms without cancellation: the up vector
is ``(fx, fy)·∂D/∂u·du`` with ``du`` up to a positive factor

    perspective plane:  du ∝ a_xy − a_z u                       (d = (a_xy·u + a_z) / √(1 + |u|²))
    equidistant plane:  du ∝ a_xy + (K (a_xy·u) − a_z S²) u     (d = S (a_xy·u) + a_z cos θ)

with ``θ = |u|``, ``S = sin θ / θ`` and ``K = (S cos θ − 1) / θ²`` (bounded: −2/3 at 0; its
rounding is multiplied by ``|u|²``). The step is the check that the guess is good: where
it is at most ``STEP_LIMIT`` (normalised units), a root of ``D = m`` lies within about that
distance of the guess (Newton–Kantorovich: the Jacobian is smooth well inside the fold),
inside the fold's disc with a positive determinant, so the pixel is valid exactly as on
the float64 route, and one step leaves an error of the order of float32's rounding of
``D``. After the blocks, all together (few calls): a pixel whose step was short
(``START_STEP``, a positive determinant, the end inside the disc) but longer than
``STEP_LIMIT`` takes a second float32 step from the first one's end, under the same test
(``_step32``); a settled pixel within ``_F32_POLE`` rad of the zenith or nadir (looked for
in the rows the radial path's ``_rows_near_poles`` gives) keeps the float32 validity and
Jacobian and takes one float64 Newton step and the float64 tail (``_tail64``: ``asin``
amplifies the error of ``d`` there); the others — no guess (near the fold, where the
nodes are not all inside ``F32_INSIDE`` of its radius), a long step, a step that leaves
the disc — are computed by ``field64``, from the float32 step's end where it was short,
else from the radial guess as on the generic route (near the fold the validity is the
float64 iteration's).
Tested against the float64 field to 1e-5 rad with the same validity
(``tests/cameras/test_distortion_field.py``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _blocks as blocks
from .._backend import fill_invalid
from ._base import Array, BoolArray, FloatArray
from ._distortion_solve import COARSE_INSIDE, undistort
from ._grid import NO_PIXELS, row_blocks, working_dtype
from ._lens import _F32_POLE, near_zenith

__all__ = [
    "COARSE",
    "COARSE_SPAN",
    "F32_BLOCK",
    "F32_INSIDE",
    "LEFT_BLOCK",
    "STEP_LIMIT",
    "coarse_guess",
    "field64",
    "fill_grid",
    "toward_zenith",
]

#: Pixels between the nodes of the grid of exact inverses that starts Newton ...
COARSE = 8
#: ... whose spacing is at most this many focal lengths (``COARSE / f``; 0.008 at f = 1000).
COARSE_SPAN = 0.05
#: float32: the largest Newton step (``|Δx| + |Δy|``, normalised) of a pixel kept in float32.
STEP_LIMIT = 1e-5
#: float32: a pixel left to float64 starts from its float32 step's end when the step is at
#: most this long (normalised; with a positive determinant, inside the fold's disc): the
#: root is near (Newton–Kantorovich, as for ``STEP_LIMIT``), one or two float64 steps away.
START_STEP = 1e-3
#: float32: the guesses' nodes lie inside this fraction of the fold's radius (the step
#: decides; the float64 grid route's start keeps ``COARSE_INSIDE``).
F32_INSIDE = 0.95
#: float32: pixels per block of rows (the float32 temporaries are half the float64 ones').
F32_BLOCK = 1 << 16
#: float32: the pixels left to float64 are computed in pieces of this many (few pieces:
#: each may hold a straggler that iterates alone, at Python's cost per step).
LEFT_BLOCK = 1 << 16

Up = tuple[float, float, float]


def fill_grid(
    lens: Any, up: FloatArray, latitude: FloatArray, valid: BoolArray
) -> NDArray[np.intp]:
    """Write the field of every pixel (module docstring); ``NO_PIXELS`` (none left over)."""
    h, w = lens.height, lens.width
    ax, ay, az = (float(v) for v in lens.up_direction)
    a = (ax, ay, az)
    mx = (np.arange(w, dtype=np.float64) + 0.5 - lens.cx) / lens.fx
    my = (np.arange(h, dtype=np.float64) + 0.5 - lens.cy) / lens.fy
    with np.errstate(all="ignore"):
        single = working_dtype(up.dtype, lens.fx, lens.fy) == np.float32
        if single and COARSE / min(lens.fx, lens.fy) <= COARSE_SPAN:  # (else no guesses)
            _fill_float32(lens, mx, my, a, up, latitude, valid)
        else:
            guess = coarse_guess(lens, np.float64)
            for i0, i1 in row_blocks(h, w):
                shape = (i1 - i0, w)
                bx = np.broadcast_to(mx, shape)
                by = np.broadcast_to(my[i0:i1, None], shape)
                vx, vy, lat, ok = field64(lens, bx, by, guess(i0, i1), a)
                up[i0:i1, :, 0] = vx
                up[i0:i1, :, 1] = vy
                latitude[i0:i1] = lat
                valid[i0:i1] = ok
    fill_invalid(up, latitude, valid)
    return NO_PIXELS


def field64(
    lens: Any, mx: Array, my: Array, start: tuple[Array, Array] | None, a: Up
) -> tuple[Array, Array, Array, BoolArray]:
    """Unit up vector, latitude and validity at normalised points ``(mx, my)``, in float64.

    ``start``: first guesses of the undistorted points (NaN: the radial one); ``a`` the
    up direction. Within 1e-3 rad of the zenith or nadir the latitude is the precise
    ``atan2`` form and the zenith test applies (``near_zenith``).
    """
    ux, uy, ok, jacobian = undistort(lens, mx, my, start)
    return _tail64(lens, ux, uy, ok, jacobian, a)


def _tail64(
    lens: Any,
    ux: Array,
    uy: Array,
    ok: BoolArray,
    jacobian: tuple[Array, Array, Array, Array],
    a: Up,
) -> tuple[Array, Array, Array, BoolArray]:
    """``field64`` from the undistorted points ``u``, their validity and ``∂D/∂u`` there."""
    ax, ay, az = a
    j11, j12, j21, j22 = jacobian
    rx, ry, rz, angle = lens._rays_and_angle(ux, uy)
    d = ax * rx + ay * ry + az * rz
    lat = np.arcsin(d)
    tx, ty, tz = ax - d * rx, ay - d * ry, az - d * rz
    dx, dy = lens._plane_differential(rx, ry, rz, tx, ty, tz, angle)
    vx = lens.fx * (j11 * dx + j12 * dy)
    vy = lens.fy * (j21 * dx + j22 * dy)
    norm = np.sqrt(vx * vx + vy * vy)
    ok &= (norm > 0) & (norm < np.inf)
    vx /= norm
    vy /= norm
    near_zenith(d, lat, ok, a, _masked(rx, ry, rz))
    return vx, vy, lat, ok


def _fill_float32(
    lens: Any,
    mx: Array,
    my: Array,
    a: Up,
    up: FloatArray,
    latitude: FloatArray,
    valid: BoolArray,
) -> None:
    """The float32 grid path (module docstring), into the float32 outputs."""
    dt = np.float32
    h, w = lens.height, lens.width
    mx32, my32 = mx.astype(dt)[None, :], my.astype(dt)[:, None]
    guess = coarse_guess(lens, dt, F32_INSIDE)
    pole_rows = lens._rows_near_poles(1.5 * _F32_POLE, a)
    cos_pole = math.cos(_F32_POLE)
    flat_up = up.reshape(-1, 2)
    flat_latitude, flat_valid = latitude.reshape(-1), valid.reshape(-1)
    again: list[NDArray[np.intp]] = []  # a second float32 step (a short first one)
    again_x: list[FloatArray] = []
    again_y: list[FloatArray] = []
    polish: list[NDArray[np.intp]] = []  # settled near a pole: one float64 step
    polish_x: list[FloatArray] = []
    polish_y: list[FloatArray] = []
    left: list[NDArray[np.intp]] = []  # float64 (from a guess, or the radial one: NaN)
    starts_x: list[Array] = []
    starts_y: list[Array] = []

    def sort(
        index: NDArray[np.intp] | int,
        good: BoolArray,
        near: BoolArray,
        step: FloatArray,
        ux: FloatArray,
        uy: FloatArray,
        first: bool,
    ) -> None:
        """File the pixels the step did not settle, or near a pole.

        ``index``: their flat indices, or the first one's of a block. The first pass
        files a pixel with a short step (``START_STEP``) for a second float32 step from
        its end; the others (and all after the second pass) for float64, from the step's
        end where it is short, else from the radial guess (NaN).
        """
        redo = ~good
        redo |= near
        if not redo.any():
            return
        k = np.flatnonzero(redo)
        at = k + index if isinstance(index, int) else index[k]
        settled = good[k]  # near a pole: the float64 tail after one float64 step
        if settled.any():
            polish.append(at[settled])
            polish_x.append(ux[k[settled]])
            polish_y.append(uy[k[settled]])
            k, at = k[~settled], at[~settled]
        short = step[k] <= START_STEP  # False for NaN: a start near the root
        if first:  # a second float32 step where short
            second = short
            again.append(at[second])
            again_x.append(ux[k[second]])
            again_y.append(uy[k[second]])
            k, short, at = k[~second], short[~second], at[~second]
        left.append(at)
        starts_x.append(np.where(short, ux[k], np.nan))
        starts_y.append(np.where(short, uy[k], np.nan))

    for i0, i1 in blocks.row_blocks(h, w, F32_BLOCK):
        gx, gy = guess(i0, i1)
        lat, ok = latitude[i0:i1], valid[i0:i1]
        vx, vy = up[i0:i1, :, 0], up[i0:i1, :, 1]
        good, step, d, ux, uy = _step32(lens, gx, gy, mx32, my32[i0:i1], a, (vx, vy, lat, ok))
        near = np.abs(d) >= cos_pole if pole_rows[i0:i1].any() else np.zeros_like(good)
        sort(
            i0 * w, good.reshape(-1), near.reshape(-1), step.reshape(-1), ux.reshape(-1),
            uy.reshape(-1), first=True,
        )  # fmt: skip
    if again:  # the second step, together: from the first one's end
        index = np.concatenate(again)
        ii, jj = np.divmod(index, w)
        gx, gy = np.concatenate(again_x), np.concatenate(again_y)
        vx, vy, lat = (np.empty(index.size, dtype=dt) for _ in range(3))
        ok = np.empty(index.size, dtype=bool)
        good, step, d, ux, uy = _step32(
            lens, gx, gy, mx32[0, jj], my32[ii, 0], a, (vx, vy, lat, ok)
        )
        flat_up[index, 0], flat_up[index, 1], flat_latitude[index] = vx, vy, lat
        flat_valid[index] = ok
        sort(index, good, np.abs(d) >= cos_pole, step, ux, uy, first=False)
    if polish:  # validity and Jacobian from float32, the point and the tail in float64
        index = np.concatenate(polish)
        ii, jj = np.divmod(index, w)
        ux = np.concatenate(polish_x).astype(np.float64)
        uy = np.concatenate(polish_y).astype(np.float64)
        ex, ey, *jacobian = lens._distort(ux, uy, jacobian=True)
        j11, j12, j21, j22 = jacobian
        ex -= mx[jj]
        ey -= my[ii]
        inv = 1.0 / (j11 * j22 - j12 * j21)  # positive (the float32 step's test)
        ux -= (j22 * ex - j12 * ey) * inv
        uy -= (j11 * ey - j21 * ex) * inv
        vx64, vy64, lat64, ok64 = _tail64(lens, ux, uy, flat_valid[index], jacobian, a)
        flat_up[index, 0] = vx64
        flat_up[index, 1] = vy64
        flat_latitude[index] = lat64
        flat_valid[index] = ok64
    if not left:
        return
    # the pixels left, together (fewer, larger calls; the radial inverse's table)
    pixels = np.concatenate(left)
    from_x, from_y = np.concatenate(starts_x), np.concatenate(starts_y)
    for j0 in range(0, pixels.size, LEFT_BLOCK):
        part = pixels[j0 : j0 + LEFT_BLOCK]
        ii, jj = np.divmod(part, w)
        start = (from_x[j0 : j0 + LEFT_BLOCK], from_y[j0 : j0 + LEFT_BLOCK])
        vx64, vy64, lat64, ok64 = field64(lens, mx[jj], my[ii], start, a)
        flat_up[part, 0] = vx64
        flat_up[part, 1] = vy64
        flat_latitude[part] = lat64
        flat_valid[part] = ok64


def _step32(
    lens: Any,
    gx: FloatArray,
    gy: FloatArray,
    mx: FloatArray,
    my: FloatArray,
    a: Up,
    out: tuple[FloatArray, FloatArray, FloatArray, BoolArray],
) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """One float32 Newton step from the guesses ``g`` of ``D(u) = m``, and the field there.

    Writes the unit up vector (from ``D``'s Jacobian at the guess), the latitude and
    whether the up vector is finite into ``out``. Returns ``good`` (the step settles the
    pixel: at most ``STEP_LIMIT``, a positive determinant, the step's end inside the
    fold's disc), the step's length ``|Δx| + |Δy|`` where the determinant is positive and
    the end inside the disc (NaN elsewhere and without a guess), ``d = a·s`` and the end
    ``u`` of the step.
    """
    dt = np.float32
    ax, ay, _ = a
    vx_out, vy_out, lat, ok = out
    ex, ey, j11, j12, j21, j22 = lens._terms.distort(gx, gy, jacobian=True)
    ex -= mx
    ey -= my
    det = j11 * j22
    det -= j12 * j21
    inv = np.divide(1.0, det, dtype=dt)
    sx = j22 * ex
    sx -= j12 * ey
    sx *= inv
    sy = j11 * ey
    sy -= j21 * ex
    sy *= inv
    ux, uy = gx - sx, gy - sy
    np.abs(sx, out=sx)
    np.abs(sy, out=sy)
    sx += sy
    t2 = ux * ux
    t2 += uy * uy
    fine = det > 0
    fine &= t2 < dt(lens.fold_radius**2)  # inside the fold's disc
    good = sx <= STEP_LIMIT  # False for NaN (no guess) and inf
    good &= fine
    step = np.where(fine, sx, np.nan)
    d, k = toward_zenith(ux, uy, t2, a, bool(lens.equidistant))
    np.arcsin(d, out=lat)
    dmx = k * ux  # du ∝ a_xy + k u
    dmx += ax
    dmy = k * uy
    dmy += ay
    vx = j11 * dmx
    vx += j12 * dmy
    vx *= dt(lens.fx)
    vy = j21 * dmx
    vy += j22 * dmy
    vy *= dt(lens.fy)
    norm = vx * vx
    norm += vy * vy
    np.sqrt(norm, out=norm)
    np.divide(vx, norm, out=vx_out)
    np.divide(vy, norm, out=vy_out)
    np.greater(norm, 0, out=ok)
    ok &= norm < np.inf
    return good, step, d, ux, uy


def toward_zenith(
    ux: FloatArray, uy: FloatArray, t2: FloatArray, a: Up, equidistant: bool
) -> tuple[FloatArray, FloatArray | float]:
    """``d = a·s`` of the rays of undistorted points ``u``, and ``k``: ``du ∝ a_xy + k u``.

    ``du`` is the derivative of the undistorted point along the tangent of the ray ``s``
    toward the zenith ``a``, up to a positive factor (module docstring): ``k = −a_z`` on the
    perspective plane, ``K (a_xy·u) − a_z S²`` on the equidistant one. In the dtype of
    ``u``; ``t2 = |u|²`` is overwritten.
    """
    ax, ay, az = a
    au = ax * ux
    au += ay * uy
    if not equidistant:
        np.add(t2, 1.0, out=t2)
        np.sqrt(t2, out=t2)
        au += az
        au /= t2
        return au, -az
    theta = np.sqrt(t2)
    c = np.cos(theta)
    s = np.sin(theta)
    with np.errstate(invalid="ignore"):
        s /= theta
    s[theta == 0] = 1.0  # S = sin θ / θ, 1 at the centre
    d = s * au
    d += az * c
    k = s * c
    k -= 1.0
    with np.errstate(invalid="ignore"):
        k /= t2
    k[t2 == 0] = 0.0  # K's term is 0 at the centre
    k *= au
    s *= s
    s *= az
    k -= s
    return d, k


def coarse_guess(
    lens: Any, dtype: Any, inside: float = COARSE_INSIDE
) -> Callable[[int, int], tuple[Array, Array]]:
    """First guesses of the lens' pixel centres: the cubic interpolation of exact inverses.

    The inverse is solved (``undistort``, float64) on a grid of every ``COARSE``-th pixel
    (one node beyond each side) and interpolated by 4-point Lagrange cubics, separably, in
    ``dtype`` (error ~ (``COARSE``/f)⁴ · |u⁗|: measured 7e-8 for OPENCV and 8e-7 for the
    thin-prism fisheye at 1280×720, where one Newton step converges). Pixels whose 16
    nodes are not all valid and inside ``inside`` of the fold's radius get NaN (the
    radial guess; ``COARSE_INSIDE``: near the fold the float64 iteration starts where the
    generic route's does). So do all pixels when the nodes lie more than ``COARSE_SPAN``
    focal lengths apart (a focal of a few pixels: the cubic's error bound does not hold,
    and a wild guess fails Newton). The guesses do not depend on the orientation: the
    nodes, interpolated across, are kept for the last few cameras (``_across``).

    Returns ``rows(i0, i1) -> (gx, gy)`` of shape ``(i1 − i0, width)`` (views of one
    array).
    """
    s = COARSE
    w, h = lens.width, lens.height
    if s / min(lens.fx, lens.fy) > COARSE_SPAN:  # nodes too far apart to interpolate
        none = np.full((h, w), np.nan, dtype=dtype)
        return lambda i0, i1: (none[i0:i1], none[i0:i1])
    across = _across(lens.replace(roll=0.0, pitch=0.0), np.dtype(dtype), inside)

    whole: list[Array] = []  # every row at once (8 phases, not 8 per block of rows)

    def rows(i0: int, i1: int) -> tuple[Array, Array]:
        if not whole:
            whole.append(_cubic_rows(across, 0, h, s))  # (h, 2, w)
        g = whole[0][i0:i1]
        return g[:, 0], g[:, 1]

    return rows


@functools.lru_cache(maxsize=8)  # 1 MiB each at 1280×720 in float32
def _across(lens: Any, dtype: np.dtype[Any], inside: float) -> Array:
    """The inverses at the nodes of ``coarse_guess``, interpolated across: (node rows, 2, W).

    Read-only. NaN where a node is invalid or beyond ``inside`` of the fold's radius.
    """
    s = COARSE
    w, h = lens.width, lens.height
    kx = np.arange(-1, (w - 1) // s + 3)
    ky = np.arange(-1, (h - 1) // s + 3)
    x0, y0 = (0.5 - lens.cx) / lens.fx, (0.5 - lens.cy) / lens.fy
    nx, ny = np.meshgrid(x0 + kx * (s / lens.fx), y0 + ky * (s / lens.fy))
    with np.errstate(all="ignore"):
        ux, uy, ok, _ = undistort(lens, nx, ny)
    rim = inside * lens.fold_radius
    ok &= ux * ux + uy * uy < rim * rim
    ux, uy = np.where(ok, ux, np.nan), np.where(ok, uy, np.nan)
    # across the node rows once (x and y together), down in each block: long contiguous
    # rows, no gather; a NaN node spreads to the pixels that use it
    nodes = np.stack([ux, uy], axis=1).astype(dtype)  # (node rows, 2, node columns)
    out = np.ascontiguousarray(_cubic_rows(nodes.transpose(2, 1, 0), 0, w, s).transpose(2, 1, 0))
    out.setflags(write=False)
    return out


def _cubic_weights(f: Array) -> Array:
    """The 4-point Lagrange cubic's weights of the nodes at −1, 0, 1, 2 at ``f``: (4, …)."""
    out: Array = np.stack(
        [
            -f * (f - 1.0) * (f - 2.0) / 6.0,
            (f + 1.0) * (f - 1.0) * (f - 2.0) / 2.0,
            -(f + 1.0) * f * (f - 2.0) / 2.0,
            (f + 1.0) * f * (f - 1.0) / 6.0,
        ]
    )
    return out


def _cubic_rows(nodes: Array, first: int, n: int, step: int) -> Array:
    """Rows ``first … first+n−1`` interpolated from node rows every ``step`` rows from ``−step``.

    Row ``i`` lies in the interval of node row ``i // step + 1`` at ``f = (i % step) /
    step``: the 4-point Lagrange cubic of the node rows at offsets −1, 0, 1, 2 (exact for
    cubics), in the nodes' dtype. The rows of one phase ``f`` share their weights: slices,
    no gather.
    """
    out = np.empty((n, *nodes.shape[1:]), dtype=nodes.dtype)
    phases = _cubic_weights(np.arange(step) / step).astype(nodes.dtype)  # (4, step)
    for phase in range(min(step, n)):
        i = first + phase  # the block's rows of this phase: i, i + step, …
        weights = phases[:, i % step]
        count = len(range(phase, n, step))
        into = out[phase::step]
        j = i // step
        np.multiply(nodes[j : j + count], weights[0], out=into)
        term = np.empty_like(into)
        for a in range(1, 4):
            np.multiply(nodes[j + a : j + a + count], weights[a], out=term)
            into += term
    return out


def _masked(rx: Array, ry: Array, rz: Array) -> Callable[[BoolArray], tuple[Array, Array, Array]]:
    """The rays of the masked pixels, for ``near_zenith``."""

    def rays(mask: BoolArray) -> tuple[Array, Array, Array]:
        return rx[mask], ry[mask], rz[mask]

    return rays
