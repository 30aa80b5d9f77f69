"""Assertions that say where and by how much two fields or cameras differ."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera
from ..fields import PerspectiveField, perspective_at, perspective_field
from ..transforms import Transform
from .strategies import TransformFactory

__all__ = [
    "angle_difference",
    "assert_cameras_close",
    "assert_equivariant",
    "assert_fields_close",
    "equivariance_tolerance",
]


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
        # A NaN where both fields are valid is the worst error, not no error.
        err = np.where(mask, np.nan_to_num(error, nan=np.inf), 0.0)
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


#: Slack of the exact transforms' comparison (float64 rounding of the camera formulas).
EXACT_ATOL = 1e-9
#: Added per resampling step: the interpolation runs on float32 channels (~1e-7 rad).
FLOAT32_ATOL = 1e-6
#: Safety factor on the interpolation bound (discrete differences estimate the
#: derivatives the bound needs; the maximum over a cell can exceed them).
SAFETY = 2.0


def _circle_diff(d: NDArray[Any]) -> NDArray[Any]:
    out: NDArray[Any] = np.arctan2(np.sin(d), np.cos(d))
    return out


def _derivative_bounds(camera: Camera) -> tuple[NDArray[Any], NDArray[Any]]:
    """Per pixel: ``(|f_xx| + |f_yy|)/8 + (|f_x| + |f_y|)/64`` for the up angle and latitude.

    Derivatives (per pixel of the camera's grid) come from the exact field at the pixel
    centre and half a pixel to either side along each axis. The first term bounds the
    bilinear remainder, the second the error of OpenCV's 1/32-pixel quantisation of the
    source position (half a step along each axis). Invalid samples count as 0 (pixels
    next to invalid ones are invalid after resampling).
    """
    h = 0.5
    xs = np.arange(camera.width) + 0.5
    ys = np.arange(camera.height) + 0.5
    grid = np.stack(np.meshgrid(xs, ys), axis=-1)
    totals = [np.zeros(grid.shape[:-1]), np.zeros(grid.shape[:-1])]
    centre = perspective_at(camera, grid)
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = h
        plus = perspective_at(camera, grid + step)
        minus = perspective_at(camera, grid - step)
        for k, (f0, fp, fm, periodic) in enumerate(
            (
                (_up_angle_of(centre), _up_angle_of(plus), _up_angle_of(minus), True),
                (centre.latitude, plus.latitude, minus.latitude, False),
            )
        ):
            dp = fp - f0
            dm = f0 - fm
            if periodic:
                dp, dm = _circle_diff(dp), _circle_diff(dm)
            first = np.nan_to_num(np.maximum(np.abs(dp), np.abs(dm)), nan=0.0) / h
            second = np.nan_to_num(np.abs(dp - dm), nan=0.0) / (h * h)
            totals[k] += second / 8.0 + first / 64.0
    return totals[0], totals[1]


def _up_angle_of(field: PerspectiveField) -> NDArray[Any]:
    out: NDArray[Any] = np.arctan2(field.up[..., 1], field.up[..., 0])
    return out


def _condition(m: NDArray[np.float64], width: int, height: int) -> NDArray[Any]:
    """Condition number of the map's Jacobian at every output pixel."""
    xs = np.arange(width) + 0.5
    ys = (np.arange(height) + 0.5)[:, None]
    j00 = m[0, 0] - xs * m[2, 0] + 0 * ys
    j01 = m[0, 1] - xs * m[2, 1] + 0 * ys
    j10 = m[1, 0] - ys * m[2, 0] + 0 * xs
    j11 = m[1, 1] - ys * m[2, 1] + 0 * xs
    s = j00**2 + j01**2 + j10**2 + j11**2
    d = np.abs(j00 * j11 - j01 * j10)
    with np.errstate(divide="ignore", invalid="ignore"):
        out: NDArray[Any] = (s + np.sqrt(np.maximum(s * s - 4 * d * d, 0))) / (2 * d)
    return np.where(np.isfinite(out), out, np.inf)


def equivariance_tolerance(
    transform: Transform, camera: Camera
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per-pixel tolerances of ``transform.field(perspective_field(camera))``, radians.

    Parameters
    ----------
    transform : Transform
        Any transform (bound to the camera's size on the fly).
    camera : Camera
        The camera of the input image.

    Returns
    -------
    up_atol, latitude_atol : ndarray, shape (H', W')
        For each output pixel, the largest error the interpolation can make there.

    Notes
    -----
    Exact steps move the tolerance map with the pixels. Each resampling step adds, on
    its source grid, ``SAFETY · [(|f_xx| + |f_yy|)/8 + (|f_x| + |f_y|)/64]`` (the
    bilinear remainder with unit pixel spacing plus OpenCV's 1/32-pixel position
    quantisation) for ``f`` = latitude and the up vector's angle, estimated by finite
    differences of the step's exact input field and maximised over each pixel's 3×3
    neighbourhood; the map then follows the step's inverse mapping, and the up
    tolerance is multiplied by the condition number of the step's Jacobian (a linear
    map turns an angle error by at most that factor). Each resampling step also adds
    ``FLOAT32_ATOL`` (its float32 channels); ``EXACT_ATOL`` is added at the end.
    """
    from scipy.ndimage import maximum_filter

    t = transform.bind(camera.width, camera.height)
    shape = (camera.height, camera.width)
    up_tol = np.zeros(shape)
    lat_tol = np.zeros(shape)
    cam = camera
    for step in t.steps:
        if step.exact:
            up_tol = step.image(up_tol)
            lat_tol = step.image(lat_tol)
        else:
            up_bound, lat_bound = _derivative_bounds(cam)
            up_tol = maximum_filter(up_tol + SAFETY * up_bound + FLOAT32_ATOL, size=3)
            lat_tol = maximum_filter(lat_tol + SAFETY * lat_bound + FLOAT32_ATOL, size=3)
            up_tol = step.image(up_tol, interpolation="nearest", border="replicate")
            lat_tol = step.image(lat_tol, interpolation="nearest", border="replicate")
            w, h = step.output_size
            up_tol = up_tol * _condition(step.matrix, w, h)
        cam = step.camera(cam)
    return up_tol + EXACT_ATOL, lat_tol + EXACT_ATOL


def _worst(error: NDArray[Any], tolerance: NDArray[Any], mask: NDArray[np.bool_]) -> str | None:
    excess = np.where(mask, error - tolerance, -np.inf)
    if not excess.size or not np.any(excess > 0):
        return None
    index = np.unravel_index(int(np.argmax(excess)), excess.shape)
    where = tuple(int(i) for i in index)
    n = int((excess > 0).sum())
    return (
        f"{math.degrees(float(error[index])):.6g}° ({float(error[index]):.3g} rad) at pixel "
        f"{where} (row, column), tolerance there {float(tolerance[index]):.3g} rad; "
        f"{n} pixel(s) beyond tolerance"
    )


def assert_equivariant(
    transform: Transform | TransformFactory,
    camera: Camera,
    *,
    atol: float | None = None,
) -> None:
    """Raise ``AssertionError`` unless ``transform`` commutes with field generation.

    Checks ``transform.field(perspective_field(camera))`` against
    ``perspective_field(transform.camera(camera))`` (both float64).

    Parameters
    ----------
    transform : Transform or TransformFactory
        A transform (bound to the camera's size, or unbound), or a factory drawn by
        [`pfields.testing.transforms`][pfields.testing.transforms], which is built for the camera's
        size.
    camera : Camera
        Camera of the input image.
    atol : float, optional
        A uniform tolerance in radians on up-vector angles and latitudes. By default:
        ``EXACT_ATOL`` (1e-9 rad) for exact transforms and compositions of them; for
        resampling ones the per-pixel interpolation bound of
        [`equivariance_tolerance`][pfields.testing.assertions.equivariance_tolerance].

    Notes
    -----
    Exact transforms must give the same validity mask. Resampling ones are compared on
    the pixels they mark valid (whose source neighbourhood is valid); those must be
    valid for the transformed camera too. The message names the worst pixel (largest
    excess over its tolerance), its error and tolerance.
    """
    if isinstance(transform, TransformFactory):
        t = transform(camera.width, camera.height)
    elif isinstance(transform, Transform):
        t = transform.bind(camera.width, camera.height)
    else:
        raise TypeError(f"transform must be a pfields transform; got {type(transform).__name__}")
    actual = t.field(perspective_field(camera))
    desired = perspective_field(t.camera(camera))
    label = f"{t!r} on {camera!r}"
    if actual.shape != desired.shape:
        raise AssertionError(f"field shapes differ: {actual.shape} vs {desired.shape}; {label}")
    if t.exact:
        mismatch = actual.valid != desired.valid
        if mismatch.any():
            where = tuple(int(i) for i in np.argwhere(mismatch)[0])
            raise AssertionError(
                f"validity masks differ at {int(mismatch.sum())} pixel(s), the first at {where} "
                f"(transformed {bool(actual.valid[where])}, camera {bool(desired.valid[where])})"
                f"; {label}"
            )
    else:
        extra = actual.valid & ~desired.valid
        if extra.any():
            where = tuple(int(i) for i in np.argwhere(extra)[0])
            raise AssertionError(
                f"{int(extra.sum())} pixel(s) are valid after the transform but not for the "
                f"transformed camera, the first at {where}; {label}"
            )
    if atol is not None:
        up_tol = np.full(actual.shape, float(atol))
        lat_tol = up_tol
    elif t.exact:
        up_tol = np.full(actual.shape, EXACT_ATOL)
        lat_tol = up_tol
    else:
        up_tol, lat_tol = equivariance_tolerance(t, camera)
    mask = actual.valid
    for name, error, tol in (
        ("up", _up_angle(actual.up, desired.up), up_tol),
        ("latitude", np.abs(angle_difference(actual.latitude, desired.latitude)), lat_tol),
    ):
        message = _worst(np.where(mask, error, 0.0), tol, mask)
        if message is not None:
            raise AssertionError(f"{name} is not equivariant: differs by up to {message}; {label}")
