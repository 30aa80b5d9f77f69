"""Initial guesses that need no prior: closed forms and the paper's heuristic.

Every routine returns candidate parameter vectors;
[`candidates`][pfields.calibration.ModelCalibration.candidates] collects them and
the caller keeps the one of lowest robust cost. All closed forms work in normalised
pixel coordinates ``(x − W/2)/S, (y − H/2)/S`` with ``S = max(W, H)/2``, which keeps the
linear systems well conditioned.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .problem import F64, Problem, Samples

#: Vertical fields of view (radians) tried when a focal is searched on a grid.
VFOV_GRID = np.radians(np.linspace(4.0, 176.0, 44))
#: At most this many samples enter the grid searches.
GRID_SAMPLES = 512
#: Latitude errors (radians) are truncated here in the grid searches' costs.
TRUNCATE = 0.1


@dataclasses.dataclass(frozen=True)
class _Frame:
    """Normalised coordinates of the samples."""

    x: F64
    y: F64
    scale: float
    ox: float
    oy: float


def _frame(problem: Problem, samples: Samples) -> _Frame:
    scale = max(problem.width, problem.height) / 2.0
    ox, oy = problem.width / 2.0, problem.height / 2.0
    return _Frame((samples.xy[:, 0] - ox) / scale, (samples.xy[:, 1] - oy) / scale, scale, ox, oy)


def angles(a: F64) -> tuple[float, float]:
    """Roll and pitch of a world-up vector (any length)."""
    horizontal = math.hypot(float(a[0]), float(a[1]))
    pitch = math.atan2(float(a[2]), horizontal)
    roll = math.atan2(-float(a[0]), -float(a[1])) if horizontal > 0 else 0.0
    return roll, pitch


def thin(samples: Samples, count: int) -> NDArray[np.intp]:
    """Indices of at most ``count`` samples, evenly spread over the sample order."""
    n = samples.count
    if n <= count:
        return np.arange(n, dtype=np.intp)
    out: NDArray[np.intp] = np.linspace(0, n - 1, count).round().astype(np.intp)
    return out


def conic(
    problem: Problem, samples: Samples, frame: _Frame
) -> tuple[float, float, float, float, F64] | None:
    """Closed form of the pinhole from latitudes alone.

    Returns ``(fx, fy, cx, cy, a)`` in normalised coordinates, or None if degenerate.

    Notes
    -----
    With ``ω = K⁻ᵀ K⁻¹`` (the image of the absolute conic) and the horizon line
    ``l = K⁻ᵀ a``, a pixel ``x = (x, y, 1)`` of latitude ``φ`` satisfies
    ``sin²φ · xᵀ ω x = (l·x)² = xᵀ (l lᵀ) x``: one equation per pixel, linear in the
    entries of ``ω`` (zero skew; square pixels unless ``separate_focals``) and of the
    symmetric ``M = l lᵀ`` together. The null vector of the stacked system (the
    smallest eigenvector of its Gram matrix) gives ``K`` from ``ω`` and ``l`` as the
    leading eigenvector of ``M``; ``a = Kᵀ l`` with the sign that makes ``a·r`` agree
    with the observed latitudes. On an exact field the result is exact.
    """
    px = (problem.cx - frame.ox) / frame.scale
    py = (problem.cy - frame.oy) / frame.scale
    x = frame.x if problem.estimate_cx else frame.x - px
    y = frame.y if problem.estimate_cy else frame.y - py
    s2 = np.sin(samples.latitude) ** 2
    cols: list[F64] = []
    if problem.separate_focals:
        cols += [s2 * x * x, s2 * y * y]
    else:
        cols.append(s2 * (x * x + y * y))
    if problem.estimate_cx:
        cols.append(2 * s2 * x)
    if problem.estimate_cy:
        cols.append(2 * s2 * y)
    one = np.ones_like(x)
    cols += [s2, -x * x, -2 * x * y, -y * y, -2 * x, -2 * y, -one]
    a_mat = np.stack(cols, axis=1) * np.sqrt(samples.weight)[:, None]
    norms = np.linalg.norm(a_mat, axis=0)
    if not np.all(norms > 0) or a_mat.shape[0] < a_mat.shape[1]:
        return None
    scaled = a_mat / norms
    try:
        # null vector from the small Gram matrix (a tall SVD is slow with threaded BLAS)
        v = np.linalg.eigh(scaled.T @ scaled)[1][:, 0] / norms
    except np.linalg.LinAlgError:
        return None
    k = 0
    alpha = v[k]
    alpha_y = v[k + 1] if problem.separate_focals else alpha
    k += 2 if problem.separate_focals else 1
    if alpha < 0:
        v, alpha, alpha_y = -v, -alpha, -alpha_y
    beta_x = beta_y = 0.0
    if problem.estimate_cx:
        beta_x = float(v[k])
        k += 1
    if problem.estimate_cy:
        beta_y = float(v[k])
        k += 1
    gamma = v[k]
    m11, m12, m22, m13, m23, m33 = v[k + 1 : k + 7]
    if not (alpha > 0 and alpha_y > 0):
        return None
    cx = -beta_x / alpha
    cy = -beta_y / alpha_y
    kk = gamma - beta_x * beta_x / alpha - beta_y * beta_y / alpha_y
    if not kk > 0:
        return None
    fx, fy = math.sqrt(kk / alpha), math.sqrt(kk / alpha_y)
    m = np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]]) / kk
    eigenvalues, eigenvectors = np.linalg.eigh(m)
    if not eigenvalues[-1] > 0:
        return None
    line = math.sqrt(eigenvalues[-1]) * eigenvectors[:, -1]
    a = np.array([fx * line[0], fy * line[1], cx * line[0] + cy * line[1] + line[2]])
    norm = float(np.linalg.norm(a))
    if not (norm > 0 and math.isfinite(norm)):
        return None
    a /= norm
    # the rays r = q/‖q‖, q = ((x − cx)/fx, (y − cy)/fy, 1), only for the sign of a·r
    qx, qy = (x - cx) / fx, (y - cy) / fy
    along = (qx * a[0] + qy * a[1] + a[2]) / np.sqrt(qx * qx + qy * qy + 1.0)
    if np.sum(samples.weight * np.sin(samples.latitude) * along) < 0:
        a = -a
    if not problem.estimate_cx:
        cx += px
    if not problem.estimate_cy:
        cy += py
    return fx, fy, cx, cy, a


def vanishing_point(samples: Samples, frame: _Frame) -> F64 | None:
    """The vertical vanishing point ``V`` (homogeneous, normalised coordinates).

    Notes
    -----
    The up line through pixel ``x`` along ``u`` is ``m = (x, y, 1) × (ux, uy, 0)``; the
    vanishing point is the least-squares meeting point of all of them, the
    eigenvector of ``Σ m mᵀ`` with the smallest eigenvalue (the smallest right
    singular vector of the stacked lines). It may be
    at infinity (``V_z ≈ 0``, pitch 0) or inside the image (pitch near ±90°). Its sign
    is chosen so that the predicted up ``(V_x − x V_z, V_y − y V_z)``, which points
    from ``x`` toward ``V`` when ``V_z > 0`` (the zenith) and away from it when
    ``V_z < 0`` (the nadir), agrees with most observed up vectors: so ``V ∝ K a``
    with the right sign, and the roll is never off by 180°.
    """
    ux, uy = samples.up[:, 0], samples.up[:, 1]
    lines = np.stack([-uy, ux, frame.x * uy - frame.y * ux], axis=1)
    lines *= np.sqrt(samples.weight)[:, None]
    if lines.shape[0] < 2:
        return None
    try:
        v = np.linalg.eigh(lines.T @ lines)[1][:, 0]
    except np.linalg.LinAlgError:
        return None
    agreement = (v[0] - frame.x * v[2]) * ux + (v[1] - frame.y * v[2]) * uy
    if np.sum(samples.weight * np.sign(agreement)) < 0:
        v = -v
    out: F64 = v
    return out


def _focal_from_vanishing_point(
    samples: Samples, frame: _Frame, v: F64, px: float, py: float, height: float
) -> tuple[float, F64]:
    """Focal (normalised) and world up for a vanishing point and principal point.

    ``a ∝ K⁻¹ V = ((V_x − px V_z)/f, (V_y − py V_z)/f, V_z)``; the focal is the grid
    value whose latitudes ``asin(a·r)`` best match the observed ones (mean error,
    truncated at 0.1 rad).
    """
    idx = thin(samples, GRID_SAMPLES)
    x, y, lat = frame.x[idx] - px, frame.y[idx] - py, samples.latitude[idx]
    f = (height / frame.scale / 2.0) / np.tan(VFOV_GRID / 2.0)  # (G,)
    dx, dy = v[0] - px * v[2], v[1] - py * v[2]
    a = np.stack([np.full_like(f, dx) / f, np.full_like(f, dy) / f, np.full_like(f, v[2])], 1)
    a /= np.linalg.norm(a, axis=1)[:, None]
    num = a[:, 0:1] * x + a[:, 1:2] * y + a[:, 2:3] * f[:, None]
    den = np.sqrt(x * x + y * y + f[:, None] ** 2)
    predicted = np.arcsin(np.clip(num / den, -1.0, 1.0))
    cost = np.minimum(np.abs(predicted - lat), TRUNCATE).mean(axis=1)
    best = int(np.argmin(cost))
    return float(f[best]), a[best]


def _heuristic(
    problem: Problem, samples: Samples, frame: _Frame
) -> tuple[float, float, float] | None:
    """The paper's initialisation: roll and pitch at the centre, vfov from top − bottom.

    Returns ``(roll, pitch, f)`` with ``f`` normalised, for a centred principal point.
    """
    d = frame.x**2 + frame.y**2
    i = int(np.argmin(d))
    ux, uy = samples.up[i]
    roll = math.atan2(-ux, -uy)
    pitch = float(samples.latitude[i])
    column = np.abs(frame.x) <= np.abs(frame.x[i]) + 1e-12
    vfov = math.radians(60.0)
    if np.count_nonzero(column) >= 2:
        ys = frame.y[column]
        top, bottom = int(np.argmin(ys)), int(np.argmax(ys))
        span = float(samples.latitude[column][top] - samples.latitude[column][bottom])
        extent = float(ys[bottom] - ys[top]) * frame.scale
        if span > 1e-6 and extent > 0:
            # latitude span over the sampled extent, scaled to the full height
            vfov = min(math.radians(170.0), span * problem.height / extent)
    f = (problem.height / frame.scale / 2.0) / math.tan(vfov / 2.0)
    return roll, pitch, f


def pinhole_candidates(problem: Problem, samples: Samples) -> list[F64]:
    """Candidate ``θ`` for a pinhole (also the start of the unified model)."""
    frame = _frame(problem, samples)
    s = frame.scale
    out: list[F64] = []

    def add(roll: float, pitch: float, fx: float, fy: float, cx: float, cy: float) -> None:
        values = (roll, pitch, fx, fy, cx, cy)
        if all(math.isfinite(t) for t in values) and fx > 0 and fy > 0:
            out.append(
                problem.pack(roll, pitch, fx * s, fy * s, cx * s + frame.ox, cy * s + frame.oy)
            )

    fixed = ((problem.cx - frame.ox) / s, (problem.cy - frame.oy) / s)
    principal_points = [fixed]
    solution = conic(problem, samples, frame)
    if solution is not None:
        fx, fy, cx, cy, a = solution
        add(*angles(a), fx, fy, cx, cy)
        principal_points.insert(0, (cx, cy))
    v = vanishing_point(samples, frame)
    if v is not None:
        for px, py in principal_points:
            f, a = _focal_from_vanishing_point(samples, frame, v, px, py, problem.height)
            add(*angles(a), f, f, px, py)
    heuristic = _heuristic(problem, samples, frame)
    if heuristic is not None:
        roll, pitch, f = heuristic
        add(roll, pitch, f, f, *fixed)
    return out
