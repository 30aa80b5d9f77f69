"""A procedural 360° × 180° street scene: the built-in panorama of the demo and tests."""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._checks import check_image_size
from ..errors import InvalidInputError

__all__ = ["EYE_HEIGHT", "synthetic_panorama"]

#: Eye height above the ground plane (metres) of the synthetic scene.
EYE_HEIGHT = 1.6


@dataclasses.dataclass(frozen=True)
class _Structure:
    """A vertical prism standing on the ground: a cylinder or an upright box."""

    kind: Literal["cylinder", "box"]
    x: float
    z: float
    size: tuple[float, float]  # cylinder: (radius, radius); box: (half width, half depth)
    angle: float  # box rotation about the vertical axis
    top: float  # height above the ground, metres
    colour: tuple[float, float, float]


def _scene(seed: int) -> list[_Structure]:
    """The structures of the synthetic scene for one seed (resolution-independent)."""
    rng = np.random.default_rng(seed)
    out: list[_Structure] = []
    for _ in range(28):  # pillars, near
        distance = rng.uniform(4.0, 30.0)
        bearing = rng.uniform(-math.pi, math.pi)
        radius = rng.uniform(0.2, 0.7)
        colour = tuple(float(c) for c in rng.uniform(0.35, 0.95, 3))
        out.append(
            _Structure(
                "cylinder",
                distance * math.sin(bearing),
                distance * math.cos(bearing),
                (radius, radius),
                0.0,
                rng.uniform(3.0, 14.0),
                colour,  # type: ignore[arg-type]
            )
        )
    for _ in range(14):  # buildings, far
        distance = rng.uniform(28.0, 70.0)
        bearing = rng.uniform(-math.pi, math.pi)
        half = (float(rng.uniform(2.0, 8.0)), float(rng.uniform(2.0, 8.0)))
        colour = tuple(float(c) for c in rng.uniform(0.3, 0.8, 3))
        out.append(
            _Structure(
                "box",
                distance * math.sin(bearing),
                distance * math.cos(bearing),
                half,
                rng.uniform(-math.pi, math.pi),
                rng.uniform(8.0, 40.0),
                colour,  # type: ignore[arg-type]
            )
        )
    return out


def _cylinder_hits(
    s: _Structure, sin_lon: NDArray[np.float64], cos_lon: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Horizontal hit distance, texture coordinate and shade per panorama column."""
    b = sin_lon * s.x + cos_lon * s.z
    c = s.x * s.x + s.z * s.z - s.size[0] ** 2
    disc = b * b - c
    hit = (disc > 0) & (b > 0)
    root = np.sqrt(np.where(hit, disc, 0.0))
    distance = np.where(hit, b - root, np.inf)
    reach = np.where(hit, distance, 0.0)
    px, pz = reach * sin_lon - s.x, reach * cos_lon - s.z
    around = np.arctan2(px, pz)
    flutes = 0.8 + 0.2 * (np.cos(10 * around) > 0)
    # Light from the upper right-front; Lambert on the cylinder's normal.
    shade = 0.45 + 0.55 * np.clip((0.6 * px - 0.8 * pz) / s.size[0], 0.0, 1.0)
    return distance, around * s.size[0], shade * flutes


def _box_hits(
    s: _Structure, sin_lon: NDArray[np.float64], cos_lon: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Horizontal hit distance, position along the face and shade per column (slab test)."""
    ca, sa = math.cos(s.angle), math.sin(s.angle)
    # Ray origin and direction in the box frame (axes u, v).
    ou, ov = -(ca * s.x - sa * s.z), -(sa * s.x + ca * s.z)
    du, dv = ca * sin_lon - sa * cos_lon, sa * sin_lon + ca * cos_lon
    with np.errstate(divide="ignore", invalid="ignore"):
        t1u, t2u = (-s.size[0] - ou) / du, (s.size[0] - ou) / du
        t1v, t2v = (-s.size[1] - ov) / dv, (s.size[1] - ov) / dv
    near_u, near_v = np.minimum(t1u, t2u), np.minimum(t1v, t2v)
    far = np.minimum(np.maximum(t1u, t2u), np.maximum(t1v, t2v))
    near = np.maximum(near_u, near_v)
    hit = np.isfinite(near) & (near < far) & (near > 0)
    distance = np.where(hit, near, np.inf)
    on_u_face = near_u >= near_v  # the hit face is perpendicular to the box's u axis
    reach = np.where(hit, near, 0.0)
    pu, pv = ou + reach * du, ov + reach * dv
    along = np.where(on_u_face, pv, pu)
    shade = (
        np.where(on_u_face, 0.95, 0.65) if math.cos(s.angle) > 0 else np.where(on_u_face, 0.7, 0.9)
    )
    return distance, np.where(hit, along, 0.0), np.asarray(shade, dtype=np.float64)


def synthetic_panorama(width: int = 2048, height: int = 1024, seed: int = 0) -> NDArray[np.uint8]:
    """A procedural 360° × 180° street scene: ground grid, sky, pillars and buildings.

    Parameters
    ----------
    width, height : int, optional
        Panorama size in pixels (``width = 2·height`` for a full panorama).
    seed : int, optional
        Scene layout; the same seed gives the same scene at every resolution.

    Returns
    -------
    panorama : ndarray of uint8, shape (height, width, 3)
        RGB, [`pfields.Equirectangular.panorama`][pfields.cameras.Equirectangular.panorama] layout.

    Notes
    -----
    The eye is ``EYE_HEIGHT`` metres above a checkered ground plane (1 m squares, a
    grid line 8 cm wide every 5 m, contrast fading with distance against aliasing). 28 fluted
    cylindrical pillars (4–30 m away) and 14 upright boxes with windows (28–70 m away)
    stand on it, each a vertical prism, so its silhouette edges are world verticals. A
    world direction hits a vertical prism at a horizontal distance ``D`` that depends
    only on its longitude, and at height ``−D·tan(lat)`` relative to the eye, so every
    structure is found per column (a ray–circle or slab test) and covers a contiguous
    band of rows; a depth buffer resolves occlusions. Fully vectorised.

    Examples
    --------
    >>> import pfields as pf
    >>> pano = pf.synthetic_panorama(512, 256, seed=3)
    >>> pano.shape, pano.dtype
    ((256, 512, 3), dtype('uint8'))
    """
    w, h = check_image_size(width, height)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInputError(f"seed must be a whole number ≥ 0; got {seed!r}")
    longitude = (np.arange(w) + 0.5) * (2 * math.pi / w) - math.pi
    latitude = math.pi / 2 - (np.arange(h) + 0.5) * (math.pi / h)
    sin_lon, cos_lon = np.sin(longitude), np.cos(longitude)
    tan_lat = np.tan(latitude)
    image = np.empty((h, w, 3), dtype=np.float32)

    # Sky: horizon haze to zenith blue.
    sky = latitude >= 0
    t = np.sqrt(np.clip(np.sin(latitude[sky]), 0.0, 1.0))[:, None]
    horizon, zenith = np.array([0.86, 0.9, 0.95]), np.array([0.25, 0.45, 0.85])
    image[sky] = ((1 - t) * horizon + t * zenith)[:, None, :]

    # Ground: checker (1 m) with grid lines every 5 m, fading with distance.
    rows = np.flatnonzero(~sky)
    if rows.size:
        distance = EYE_HEIGHT / -tan_lat[rows]
        # The eye stands inside a square, off the grid lines.
        gx = distance[:, None] * sin_lon[None, :] + 0.37
        gz = distance[:, None] * cos_lon[None, :] + 0.61
        checker = ((np.floor(gx) + np.floor(gz)) % 2).astype(np.float32)
        line = (np.abs(gx - 5 * np.round(gx / 5)) < 0.04) | (
            np.abs(gz - 5 * np.round(gz / 5)) < 0.04
        )
        fade = np.exp(-distance / 30.0).astype(np.float32)[:, None]
        value = 0.5 + fade * (0.18 * (2 * checker - 1)) - 0.3 * fade * line
        ground = np.array([0.55, 0.5, 0.42], dtype=np.float32)
        haze = np.array([0.8, 0.82, 0.86], dtype=np.float32)
        mix = (1 - np.exp(-distance / 120.0)).astype(np.float32)[:, None, None]
        image[rows] = (1 - mix) * (value[..., None] * 2 * ground) + mix * haze

    # Vertical structures, one column band at a time with a depth buffer.
    depth = np.full((h, w), np.inf, dtype=np.float64)
    for s in _scene(int(seed)):
        hit_fn = _cylinder_hits if s.kind == "cylinder" else _box_hits
        dist, along, shade = hit_fn(s, sin_lon, cos_lon)
        cols = np.flatnonzero(np.isfinite(dist))
        if cols.size == 0:
            continue
        d = dist[cols]
        # Rows whose ray meets the prism between the ground and its top.
        upper = (s.top - EYE_HEIGHT) / d  # tan(lat) at the top edge
        lower = -EYE_HEIGHT / d  # tan(lat) at the foot
        band = (tan_lat[:, None] <= upper[None, :]) & (tan_lat[:, None] >= lower[None, :])
        i0 = int(np.searchsorted(-tan_lat, -upper.max()))
        i1 = int(np.searchsorted(-tan_lat, -lower.min(), side="right"))
        band = band[i0:i1]
        sub = depth[i0:i1, cols]
        closer = band & (d[None, :] < sub)
        if not closer.any():
            continue
        sub[closer] = np.broadcast_to(d[None, :], sub.shape)[closer]
        depth[i0:i1, cols] = sub
        height_above = EYE_HEIGHT + d[None, :] * tan_lat[i0:i1, None]  # metres above ground
        if s.kind == "cylinder":
            pattern = 1.0 - 0.35 * (np.abs(height_above - s.top + 0.4) < 0.2)
        else:
            wu = np.mod(along[cols], 2.5)[None, :]
            wv = np.mod(height_above, 3.2)
            window = (wu > 0.7) & (wu < 1.8) & (wv > 0.9) & (wv < 2.3) & (height_above > 1.0)
            pattern = np.where(window, 0.35, 1.0)
        lum = (pattern * shade[cols][None, :]).astype(np.float32)
        colour = np.asarray(s.colour, dtype=np.float32)
        block = image[i0:i1, cols]
        block[closer] = (lum[..., None] * colour)[closer]
        image[i0:i1, cols] = block
    out: NDArray[np.uint8] = np.clip(image * 255.0 + 0.5, 0, 255).astype(np.uint8)
    return out
