"""Hypothesis strategies for cameras and fields (small sizes, shrinking to simple cases)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from hypothesis import strategies as st

from ..cameras import Camera, Equirectangular, Pinhole, UnifiedSpherical
from ..errors import InvalidInputError
from ..fields import PerspectiveField, perspective_field

__all__ = ["cameras", "fields"]

MODELS = ("pinhole", "unified", "equirectangular")


def _range(name: str, value: tuple[float, float]) -> tuple[float, float]:
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise InvalidInputError(f"{name} must be a finite (low, high) with low ≤ high; got {value}")
    return low, high


def _angle(low: float, high: float) -> st.SearchStrategy[float]:
    """Angles in [low, high] that shrink toward 0 (or the nearest end)."""
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


@st.composite
def _camera(
    draw: st.DrawFn,
    models: Sequence[str],
    min_size: int,
    max_size: int,
    roll: tuple[float, float],
    pitch: tuple[float, float],
    vfov: tuple[float, float],
    principal_point: tuple[float, float],
    xi: tuple[float, float],
) -> Camera:
    model = draw(st.sampled_from(list(models)))
    width = draw(st.integers(min_size, max_size))
    height = draw(st.integers(min_size, max_size))
    r = draw(_angle(*roll))
    p = draw(_angle(*pitch))
    v = draw(_angle(*vfov))
    dx = draw(_angle(*principal_point)) * width
    dy = draw(_angle(*principal_point)) * height
    cx, cy = width / 2 + dx, height / 2 + dy
    if model == "pinhole":
        return Pinhole.from_fov(width, height, v, roll=r, pitch=p, cx=cx, cy=cy)
    if model == "unified":
        x = draw(_angle(*xi))
        return UnifiedSpherical.from_fov(width, height, v, x, roll=r, pitch=p, cx=cx, cy=cy)
    # An equirectangular view covering ``v`` vertically, square pixels.
    f = height / v
    return Equirectangular(width, height, f, f, cx, cy, roll=r, pitch=p)


def cameras(
    models: Sequence[str] = MODELS,
    *,
    min_size: int = 2,
    max_size: int = 48,
    roll: tuple[float, float] = (-math.pi, math.pi),
    pitch: tuple[float, float] = (-math.pi / 2 * 0.95, math.pi / 2 * 0.95),
    vfov: tuple[float, float] = (math.radians(20), math.radians(120)),
    principal_point: tuple[float, float] = (-0.3, 0.3),
    xi: tuple[float, float] = (0.0, 1.5),
) -> st.SearchStrategy[Camera]:
    """Random cameras of the given models.

    Parameters
    ----------
    models : sequence of {"pinhole", "unified", "equirectangular"}
        Models to draw from (shrinks toward the first).
    min_size, max_size : int
        Range of width and height in pixels.
    roll, pitch, vfov : (float, float)
        Ranges in radians. ``vfov`` is the centred vertical field of view (for
        equirectangular cameras, the latitude span ``H / fy``).
    principal_point : (float, float)
        Offset of the principal point from the image centre, as a fraction of the size.
    xi : (float, float)
        Range of the unified model's ``ξ``.

    Returns
    -------
    SearchStrategy[Camera]
        Shrinks toward small, level, centred cameras of the first model.
    """
    unknown = [m for m in models if m not in MODELS]
    if unknown or not models:
        raise InvalidInputError(f"models must be a non-empty subset of {MODELS}; got {models!r}")
    if not 1 <= min_size <= max_size:
        raise InvalidInputError(f"need 1 ≤ min_size ≤ max_size; got {min_size}, {max_size}")
    return _camera(
        tuple(models),
        min_size,
        max_size,
        _range("roll", roll),
        _range("pitch", pitch),
        _range("vfov", vfov),
        _range("principal_point", principal_point),
        _range("xi", xi),
    )


@st.composite
def _field(
    draw: st.DrawFn,
    camera_strategy: st.SearchStrategy[Camera],
    noise_deg: float,
    invalid_fraction: float,
) -> PerspectiveField:
    cam = draw(camera_strategy)
    field = perspective_field(cam)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    angle = rng.normal(0.0, math.radians(noise_deg), field.shape) if noise_deg else 0.0
    c, s = np.cos(angle), np.sin(angle)
    ux, uy = field.up[..., 0], field.up[..., 1]
    up = np.stack([c * ux - s * uy, s * ux + c * uy], axis=-1)
    latitude = field.latitude
    if noise_deg:
        latitude = np.clip(
            latitude + rng.normal(0.0, math.radians(noise_deg), field.shape),
            -math.pi / 2,
            math.pi / 2,
        )
    valid = field.valid & (rng.random(field.shape) >= invalid_fraction)
    return PerspectiveField(
        np.where(valid[..., None], up, np.nan), np.where(valid, latitude, np.nan), valid
    )


def fields(
    camera_strategy: st.SearchStrategy[Camera] | None = None,
    *,
    noise_deg: float = 0.0,
    invalid_fraction: float = 0.0,
) -> st.SearchStrategy[PerspectiveField]:
    """Fields of random cameras, optionally with angular noise and invalid pixels.

    Parameters
    ----------
    camera_strategy : SearchStrategy[Camera], optional
        Default :func:`cameras`.
    noise_deg : float
        Standard deviation in degrees of the Gaussian noise added to each up vector's
        angle and to each latitude (clipped to ``[-90°, 90°]``).
    invalid_fraction : float
        Probability in ``[0, 1)`` that a pixel is marked invalid.
    """
    if not (math.isfinite(noise_deg) and noise_deg >= 0):
        raise InvalidInputError(f"noise_deg must be ≥ 0; got {noise_deg}")
    if not 0 <= invalid_fraction < 1:
        raise InvalidInputError(f"invalid_fraction must lie in [0, 1); got {invalid_fraction}")
    return _field(
        cameras() if camera_strategy is None else camera_strategy,
        float(noise_deg),
        float(invalid_fraction),
    )
