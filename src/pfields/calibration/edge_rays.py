"""The vertical field of view of a fitted camera from its two edge rays, and its gradient.

``pfields.centered_vfov`` is the angle between the rays of the pixels ``(cx, cy ∓ H/2)``.
The calibration asks for those two rays twice at the fitted camera — the vfov's standard
error (``implicit_vfov_gradient``, by implicit differentiation of the two rays as
``implicit`` differentiates the samples') and the narrow-view warning (``edge_vfov``) —
so they are unprojected once per camera (``edge_rays``).
"""

from __future__ import annotations

import contextlib
import math
import weakref

import numpy as np

from ..cameras import IntrinsicCamera, centered_vfov, principal_point
from ..errors import PFieldsError
from .implicit import Vec, _along_many, _coefficient_columns, _OwnParameter
from .problem import F64, Problem

__all__ = ["edge_rays", "edge_vfov", "implicit_vfov_gradient"]


#: The rays of the centred vfov's two pixels, kept per camera (``edge_rays``): the vfov's
#: standard error and the view diagnostics ask for them at the same fitted camera.
_EDGE_RAYS: weakref.WeakKeyDictionary[IntrinsicCamera, tuple[F64, F64, Vec] | None] = (
    weakref.WeakKeyDictionary()
)


def edge_rays(camera: IntrinsicCamera) -> tuple[F64, F64, Vec] | None:
    """The pixels ``(cx, cy ∓ H/2)`` and their unit rays (``pfields.centered_vfov``'s).

    Kept per camera (one unprojection of two pixels: about a millisecond for a lens model,
    its safeguarded solves' fixed cost). None when a ray is undefined or the optical axis
    does not image at ``(cx, cy)`` (the principal point of ``centered_vfov`` is then
    another).
    """
    try:
        return _EDGE_RAYS[camera]
    except (KeyError, TypeError):  # not yet, or a camera that is not hashable
        pass
    found = _find_edge_rays(camera)
    with contextlib.suppress(TypeError):  # every plain camera is hashable
        _EDGE_RAYS[camera] = found
    return found


def _find_edge_rays(camera: IntrinsicCamera) -> tuple[F64, F64, Vec] | None:
    try:
        pp = principal_point(camera)
    except PFieldsError:
        return None
    cx, cy = float(camera.cx), float(camera.cy)
    if max(abs(pp[0] - cx), abs(pp[1] - cy)) > 1e-9 * (1.0 + abs(cx) + abs(cy)):
        return None
    x = np.array([cx, cx])
    y = np.array([cy - camera.height / 2.0, cy + camera.height / 2.0])
    with np.errstate(all="ignore"):
        rx, ry, rz, valid = camera._unproject_c(x, y)
        norm = np.sqrt(rx * rx + ry * ry + rz * rz)
        if not (bool(np.all(valid)) and bool(np.all(np.isfinite(norm) & (norm > 0)))):
            return None
        return x, y, (rx / norm, ry / norm, rz / norm)


def edge_vfov(camera: IntrinsicCamera) -> float:
    """``pfields.centered_vfov`` of the camera from its kept edge rays (``edge_rays``).

    The same angle, ``atan2(‖s1 × s2‖, s1·s2)``, to rounding; the camera's own
    ``centered_vfov`` where the edge rays do not apply.
    """
    edge = edge_rays(camera)
    if edge is None:
        return centered_vfov(camera)
    s = edge[2]
    r1 = np.array([float(c[0]) for c in s])
    r2 = np.array([float(c[1]) for c in s])
    return float(math.atan2(float(np.linalg.norm(np.cross(r1, r2))), float(r1 @ r2)))


def implicit_vfov_gradient(problem: Problem, theta: F64) -> F64 | None:
    """``∂ vfov / ∂θ`` of the centred vfov by implicit differentiation of its two rays.

    ``vfov`` is the angle between the rays ``s1, s2`` of the pixels ``(cx, cy ∓ H/2)``
    (``pfields.centered_vfov``). A parameter that moves the projection by ``∂π/∂θ_i``
    (as in ``implicit_residuals``: closed form for the focals, the distortion's closed
    forms or differences of the projection for the own parameters) moves each ray by
    ``ṡ = −M⁻¹ ∂π/∂θ_i`` on its tangent plane (``M`` the projection's derivative there),
    so ``∂vfov = −(ṡ1·s2 + s1·ṡ2) / sin vfov``. Roll, pitch and the principal point move
    neither ray (the pixels move with the principal point). One unprojection of two
    pixels instead of two per parameter (each a new camera, for a distortion model a new
    domain). None when it does not apply (a ray undefined, a vfov at 0 or π, an optical
    axis that does not image at ``(cx, cy)``): the caller differences.
    """
    try:
        camera = problem.camera(theta)
    except PFieldsError:
        return None
    edge = edge_rays(camera)
    if edge is None:
        return None
    x, y, s = edge
    cx, cy = float(camera.cx), float(camera.cy)
    with np.errstate(all="ignore"):
        # a tangent basis: e1 toward the image's x axis (the rays lie near the y–z plane)
        tx, ty, tz = 1.0 - s[0] * s[0], -s[0] * s[1], -s[0] * s[2]
        inv = 1.0 / np.sqrt(tx * tx + ty * ty + tz * tz)
        e1: Vec = (tx * inv, ty * inv, tz * inv)
        e2: Vec = (
            s[1] * e1[2] - s[2] * e1[1],
            s[2] * e1[0] - s[0] * e1[2],
            s[0] * e1[1] - s[1] * e1[0],
        )
        (m11, m21), (m12, m22) = _along_many(camera, x, y, [(s, e1), (s, e2)])
        det = m11 * m22 - m12 * m21
        cross = np.cross(np.array([c[0] for c in s]), np.array([c[1] for c in s]))
        sin_vfov = float(np.linalg.norm(cross))
        if not (bool(np.all(np.isfinite(det) & (det != 0))) and sin_vfov > 1e-9):
            return None
        v = problem.raw(theta)
        columns: list[tuple[int, F64, F64]] = []
        offset = (x - cx, y - cy)
        if problem.separate_focals:
            columns.append((3, np.zeros(2), offset[1]))
        else:
            columns.append((2, offset[0], offset[1]))
        k = problem.own_start
        closed = _coefficient_columns(camera, problem.own, s, e1)
        if closed is not None:
            columns += [
                (i, v["fx"] * gx, v["fy"] * gy) for i, (gx, gy, _, _) in enumerate(closed, start=k)
            ]
        else:
            low, high = problem.bounds()
            for i in range(k, problem.size):
                own = _OwnParameter(problem, camera, theta, i, (float(low[i]), float(high[i])))
                columns.append((i, *own.projection_derivative(s)))
        grad = np.zeros(problem.size)
        for i, gx, gy in columns:
            alpha = -(m22 * gx - m12 * gy) / det
            beta = -(m11 * gy - m21 * gx) / det
            d = [alpha * e1[j] + beta * e2[j] for j in range(3)]
            # ṡ1·s2 + s1·ṡ2
            change = sum(d[j][0] * s[j][1] + s[j][0] * d[j][1] for j in range(3))
            grad[i] = -float(change) / sin_vfov
    return grad if bool(np.isfinite(grad).all()) else None
