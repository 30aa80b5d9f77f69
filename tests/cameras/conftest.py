"""Shared checks of the lens models: independent differences of a camera's own projection."""

from __future__ import annotations

import numpy as np
import pytest


def richardson_up(cam, rays: np.ndarray, step: float = 1e-4) -> np.ndarray:
    """Unit up vectors from Richardson-extrapolated central differences of ``_project_c``.

    The derivative of the projection toward the zenith, ``(4 D(h/2) − D(h)) / 3`` with
    ``D(h) = (P(s + h t̂) − P(s − h t̂)) / 2h``: truncation error ``O(h⁴)``, independent of
    the model's analytic differential and of ``pfields.fields``.
    """
    a = cam.up_direction
    dot = rays @ a
    t = a[None, :] - dot[:, None] * rays
    t /= np.linalg.norm(t, axis=1, keepdims=True)

    def project(v: np.ndarray) -> np.ndarray:
        x, y, _ = cam._project_c(v[:, 0], v[:, 1], v[:, 2])
        return np.stack([x, y], axis=-1)

    def central(h: float) -> np.ndarray:
        return (project(rays + h * t) - project(rays - h * t)) / (2 * h)

    d = (4 * central(step / 2) - central(step)) / 3
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def up_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit 2-vectors, radians."""
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.abs(np.arctan2(cross, (a * b).sum(axis=-1)))


@pytest.fixture
def lens_checks():
    """The helpers above, for the lens tests."""
    return richardson_up, up_angle
