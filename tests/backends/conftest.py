"""Cameras of every registered model for the backend tests, drawn reproducibly."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import MODELS, Warped

#: Image size of the backend tests (small: every model runs several routes).
WIDTH, HEIGHT = 24, 18


def cameras_of(model: str, n: int = 4, seed: int = 0) -> list[pf.Camera]:
    """``n`` cameras of ``model`` (a ``Warped`` batch: homographies of pinholes)."""
    rng = np.random.default_rng(seed)
    if MODELS[model] is Warped:
        bases = pf.sample_cameras(n, rng, width=WIDTH, height=HEIGHT)
        out = []
        for base in bases:
            h = np.eye(3)
            h[:2] += rng.uniform(-0.03, 0.03, (2, 3)) * [[1, 1, WIDTH], [1, 1, HEIGHT]]
            h[2, :2] = rng.uniform(-2e-3, 2e-3, 2)
            out.append(pf.Warped(base, h, WIDTH, HEIGHT))
        return out
    return pf.sample_cameras(
        n,
        rng,
        model=model,
        width=WIDTH,
        height=HEIGHT,
        principal_point_range=(-0.15, 0.15),
        vfov_range=(np.radians(40), np.radians(100)),
    )


@pytest.fixture(params=sorted(MODELS))
def model(request: pytest.FixtureRequest) -> str:
    return str(request.param)
