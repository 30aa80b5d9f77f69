"""Assertions that say where and by how much two fields or cameras differ."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera
from ..fields import PerspectiveField

__all__ = ["angle_difference", "assert_cameras_close", "assert_fields_close"]


def angle_difference(a: NDArray[Any] | float, b: NDArray[Any] | float) -> NDArray[Any]:
    """``a − b`` on the circle, in ``(−π, π]``: ``atan2(sin Δ, cos Δ)``."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    out: NDArray[Any] = np.arctan2(np.sin(d), np.cos(d))
    return out


def _up_angle(a: NDArray[Any], b: NDArray[Any]) -> NDArray[Any]:
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    out: NDArray[Any] = np.abs(np.arctan2(cross, dot))
    return out


def assert_fields_close(
    actual: PerspectiveField,
    desired: PerspectiveField,
    *,
    up_atol: float,
    latitude_atol: float,
    valid: NDArray[np.bool_] | None = None,
) -> None:
    """Raise ``AssertionError`` unless two fields agree.

    Parameters
    ----------
    actual, desired : PerspectiveField
        Fields of the same shape.
    up_atol, latitude_atol : float
        Largest allowed up-vector angle and latitude difference, radians.
    valid : ndarray of bool, optional
        Compare only these pixels, and do not compare the validity masks. By default
        the validity masks must be equal and every valid pixel is compared.

    Notes
    -----
    Up vectors are compared by the angle between them, ``atan2(|a × b|, a · b)``. The
    message names the worst pixel, its error in degrees and the tolerance.
    """
    if actual.shape != desired.shape:
        raise AssertionError(f"field shapes differ: {actual.shape} vs {desired.shape}")
    if valid is None:
        mismatch = actual.valid != desired.valid
        if mismatch.any():
            where = tuple(int(i) for i in np.argwhere(mismatch)[0])
            raise AssertionError(
                f"validity masks differ at {int(mismatch.sum())} pixel(s), the first at {where} "
                f"(actual {bool(actual.valid[where])}, desired {bool(desired.valid[where])})"
            )
        mask = actual.valid
    else:
        mask = np.asarray(valid, dtype=bool)
        if mask.shape != actual.shape:
            raise AssertionError(f"valid has shape {mask.shape}; fields have {actual.shape}")
        both = actual.valid & desired.valid
        missing = mask & ~both
        if missing.any():
            where = tuple(int(i) for i in np.argwhere(missing)[0])
            raise AssertionError(
                f"{int(missing.sum())} pixel(s) to compare are invalid in a field, "
                f"the first at {where}"
            )
    for name, error, atol in (
        ("up", _up_angle(actual.up, desired.up), up_atol),
        ("latitude", np.abs(angle_difference(actual.latitude, desired.latitude)), latitude_atol),
    ):
        err = np.where(mask, error, 0.0)
        if not err.size:
            continue
        worst = np.unravel_index(int(np.argmax(err)), err.shape)
        if err[worst] > atol:
            where = tuple(int(i) for i in worst)
            n = int((err > atol).sum())
            raise AssertionError(
                f"{name} differs by up to {math.degrees(float(err[worst])):.6g}° "
                f"({float(err[worst]):.3g} rad) at pixel {where}; tolerance {atol:.3g} rad; "
                f"{n} pixel(s) beyond it"
            )


def assert_cameras_close(
    actual: Camera,
    desired: Camera,
    *,
    angle_atol: float = 1e-9,
    pixel_atol: float = 1e-6,
    rtol: float = 1e-9,
) -> None:
    """Raise ``AssertionError`` unless two cameras have the same model and parameters.

    Parameters
    ----------
    actual, desired : Camera
    angle_atol : float
        Tolerance in radians on roll and pitch (compared on the circle).
    pixel_atol : float
        Absolute tolerance in pixels on lengths (focals, principal point).
    rtol : float
        Relative tolerance on lengths and other parameters.
    """
    if type(actual) is not type(desired):
        raise AssertionError(
            f"camera models differ: {type(actual).__name__} vs {type(desired).__name__}"
        )
    for f in dataclasses.fields(actual):  # type: ignore[arg-type]
        a, d = getattr(actual, f.name), getattr(desired, f.name)
        if isinstance(a, Camera):
            assert_cameras_close(a, d, angle_atol=angle_atol, pixel_atol=pixel_atol, rtol=rtol)
        elif f.name in ("roll", "pitch"):
            diff = abs(float(angle_difference(a, d)))
            if diff > angle_atol:
                raise AssertionError(
                    f"{f.name} differs: {a!r} vs {d!r} ({math.degrees(diff):.3g}°; "
                    f"tolerance {angle_atol:.3g} rad)"
                )
        else:
            aa, dd = np.asarray(a, dtype=np.float64), np.asarray(d, dtype=np.float64)
            if aa.shape != dd.shape or not np.allclose(aa, dd, rtol=rtol, atol=pixel_atol):
                raise AssertionError(f"{f.name} differs: {a!r} vs {d!r}")
