"""Computing Perspective Fields: the NumPy scalar path and the generic route."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._backend import namespace
from .._blocks import row_blocks
from .._checks import float_dtype, inside_coordinate_limit, is_choice, points
from ..cameras import Camera, check_camera
from ..conventions import ZENITH_TOLERANCE
from ..errors import InvalidInputError
from ..limits import COORDINATE_LIMIT
from ._field import PerspectiveField, namespace_float_dtype

__all__ = ["FINITE_DIFFERENCE_STEP", "perspective_at", "perspective_field"]

Method = Literal["auto", "closed_form", "finite_difference"]
FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]

#: Angular step (radians) of the central difference on the tangent plane.
FINITE_DIFFERENCE_STEP = 1e-5
#: Pixels processed per block (bounds temporary memory and keeps work in cache).
_BLOCK = 1 << 14
_METHODS = ("auto", "closed_form", "finite_difference")


def _resolve_method(camera: Camera, method: str) -> str:
    if not is_choice(method, _METHODS):
        raise InvalidInputError(f"method must be one of {_METHODS}; got {method!r}")
    if method == "auto":
        return "closed_form" if camera._has_differential else "finite_difference"
    if method == "closed_form" and not camera._has_differential:
        raise InvalidInputError(
            f"method='closed_form' is not available for {type(camera).__name__}; "
            "use 'finite_difference' or 'auto'"
        )
    return method


def perspective_field(
    camera: Camera, *, method: Method = "auto", dtype: Any = None
) -> PerspectiveField:
    """The Perspective Field of every pixel of a camera's image.

    Parameters
    ----------
    camera : Camera
        Any pfields camera; a batch of ``B`` cameras, or a camera whose parameters are
        arrays (torch tensors), takes the generic route (``docs/backends.md``).
    method : {"auto", "closed_form", "finite_difference"}, optional
        ``"closed_form"`` uses the analytic derivative of the projection (models that
        have one; the model's own fast path over the whole grid where it has one, e.g.
        the separable pinhole and equirectangular formulas), ``"finite_difference"`` a
        central difference of the projection on the tangent plane (any model).
        ``"auto"`` takes the closed form where there is one.
    dtype : {float64, float32}, optional
        Output float type. The NumPy scalar path computes in float64; the grid fast
        paths compute their per-pixel stage in ``dtype`` and leave the pixels where that
        is not accurate enough (next to the zenith or nadir, at a fisheye's rim) to the
        float64 kernel, so float32 fields agree with float64 to the bound each model
        states. On the generic route ``dtype`` (a name, a NumPy dtype or the
        parameters' library's, e.g. ``torch.float32``; default: the parameters' dtype)
        is the output's: float32 parameters compute in float32, float64 parameters in
        float64 (stored in ``dtype``).

    Returns
    -------
    PerspectiveField
        ``up (H, W, 2)``, ``latitude (H, W)`` in radians, ``valid (H, W)``; pixel
        ``(i, j)`` is sampled at its centre ``(j + 0.5, i + 0.5)``. Pixels the model
        cannot unproject, and pixels looking within ``ZENITH_TOLERANCE`` of the zenith
        or nadir (up undefined), are NaN and invalid. For a batch, ``up (B, H, W, 2)``,
        ``latitude (B, H, W)``, ``valid (B, H, W)``, item ``i`` the field of
        ``camera[i]``; on the generic route the arrays are of the parameters' library,
        device and dtype (or ``dtype``), and differentiable in the parameters.

    Notes
    -----
    The generic route (any model) unprojects each pixel to its ray ``r``, takes the unit
    tangent toward the zenith ``t̂ = (a − (a·r) r) / ‖r × a‖`` and the projection's
    derivative along it: analytic (``closed_form``) or a central difference of step
    ``FINITE_DIFFERENCE_STEP`` (``finite_difference``). The grid fast paths
    (``closed_form`` only) are documented on their models ([`Pinhole`][pfields.Pinhole],
    [`UnifiedSpherical`][pfields.UnifiedSpherical],
    [`Equirectangular`][pfields.Equirectangular], [`Warped`][pfields.Warped] of a pinhole).

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, pitch_deg=10)
    >>> f = pf.perspective_field(cam)
    >>> f.up.shape, f.latitude.shape, bool(f.valid.all())
    ((48, 64, 2), (48, 64), True)
    """
    cam = check_camera(camera)
    resolved = _resolve_method(cam, method)
    if not cam._plain:
        return _field_any(cam, resolved, dtype)
    dt = float_dtype(np.float64 if dtype is None else dtype)
    h, w = cam.height, cam.width
    up = np.empty((h, w, 2), dtype=dt)
    latitude = np.empty((h, w), dtype=dt)
    valid = np.empty((h, w), dtype=bool)
    left = cam._fill_grid(up, latitude, valid) if resolved == "closed_form" else None
    if left is None:  # no fast path: the generic kernel, every pixel
        xs = np.arange(w, dtype=np.float64) + 0.5
        for i0, i1 in row_blocks(h, w, _BLOCK):
            xy = np.empty((i1 - i0, w, 2))
            xy[..., 0] = xs
            xy[..., 1] = (np.arange(i0, i1, dtype=np.float64) + 0.5)[:, None]
            _fill(cam, xy, resolved, up[i0:i1], latitude[i0:i1], valid[i0:i1])
    elif left.size:  # the pixels the fast path leaves to the generic float64 kernel
        _refine(cam, left, up, latitude, valid)
    return PerspectiveField.unchecked(up, latitude, valid)


def _refine(
    cam: Camera, pixels: NDArray[np.intp], up: FloatArray, latitude: FloatArray, valid: BoolArray
) -> None:
    """Recompute the pixels a grid fast path left to the generic kernel (flat indices)."""
    pixels = np.unique(pixels)
    if pixels.size == 0:
        return
    w = latitude.shape[-1]
    flat_up = up.reshape(-1, 2)
    flat_latitude = latitude.reshape(-1)
    flat_valid = valid.reshape(-1)
    for k0 in range(0, pixels.size, _BLOCK):
        index = pixels[k0 : k0 + _BLOCK]
        xy = np.empty((index.size, 2))
        xy[:, 0] = index % w
        xy[:, 1] = index // w
        xy += 0.5
        block_up = np.empty((index.size, 2), dtype=up.dtype)
        block_latitude = np.empty(index.size, dtype=latitude.dtype)
        block_valid = np.empty(index.size, dtype=bool)
        _fill(cam, xy, "closed_form", block_up, block_latitude, block_valid)
        flat_up[index] = block_up
        flat_latitude[index] = block_latitude
        flat_valid[index] = block_valid


def perspective_at(camera: Camera, xy: ArrayLike, *, method: Method = "auto") -> PerspectiveField:
    """The Perspective Field at arbitrary pixel positions.

    Parameters
    ----------
    camera : Camera
        Any pfields camera, or a batch of ``B`` cameras.
    xy : array_like, shape (..., 2)
        Pixel coordinates (pixel centres at ``+0.5``). The output dtype follows
        ``xy`` (float32 stays float32; integers and float16 become float64). For a
        batch, the points broadcast against it along their first axis: ``(B, N, 2)``
        gives each camera its own points, ``(1, N, 2)`` the same points to every camera,
        ``(2,)`` one point to each (``docs/backends.md``). Tensors, or a camera whose
        parameters are arrays, take the generic route; its output dtype is the common
        dtype of the points and the parameters.
    method : {"auto", "closed_form", "finite_difference"}, optional
        As in [`perspective_field`][pfields.fields.perspective_field].

    Returns
    -------
    PerspectiveField
        ``up (..., 2)``, ``latitude (...)``, ``valid (...)``: shape ``()`` for one point
        ``(x, y)``; for a batch ``(B, ...)``, item ``i`` the field of ``camera[i]`` at its
        points. Points with a non-finite coordinate or one beyond ``COORDINATE_LIMIT``
        (``1e12`` px, [`pfields.limits`][pfields.limits]) are invalid.
    """
    cam = check_camera(camera)
    resolved = _resolve_method(cam, method)
    if not cam._numpy_route(xy):
        return _at_any(cam, xy, resolved)
    p = points("xy", xy, 2)
    shape = p.shape[:-1]
    flat = p.reshape(-1, 2).astype(np.float64, copy=False)
    n = flat.shape[0]
    up = np.empty((n, 2), dtype=p.dtype)
    latitude = np.empty(n, dtype=p.dtype)
    valid = np.empty(n, dtype=bool)
    for i0 in range(0, n, _BLOCK):
        i1 = min(n, i0 + _BLOCK)
        _fill(cam, flat[i0:i1], resolved, up[i0:i1], latitude[i0:i1], valid[i0:i1])
    outside = ~inside_coordinate_limit(flat)
    if outside.any():
        valid[outside] = False
        up[outside] = np.nan
        latitude[outside] = np.nan
    return PerspectiveField.unchecked(
        up.reshape(*shape, 2), latitude.reshape(shape), valid.reshape(shape)
    )


def _fill(
    cam: Camera,
    xy: NDArray[np.float64],
    method: str,
    up_out: FloatArray,
    latitude_out: FloatArray,
    valid_out: BoolArray,
) -> None:
    """The field kernel at pixel positions ``xy (..., 2)``, written into the outputs."""
    with np.errstate(all="ignore"):
        ux, uy, latitude, valid = field_kernel(cam, xy[..., 0], xy[..., 1], method)
    up_out[..., 0] = ux
    up_out[..., 1] = uy
    latitude_out[...] = latitude
    valid_out[...] = valid


def field_kernel(cam: Camera, x: Any, y: Any, method: str) -> tuple[Any, Any, Any, Any]:
    """Unit up vector, latitude and validity at pixels ``(x, y)``: the field's one formula.

    ``cam`` is a camera as the kernels take it (``Camera._for_kernels``; a plain camera
    itself), ``x, y`` arrays of its namespace that broadcast against its parameters. The
    rays of ``cam._unproject_c`` may be of any positive length: they are normalised before
    the tangent is taken (and before ``_differential_c``, which takes unit rays).
    Written against the array API: every intermediate stays finite at invalid pixels
    (safe operands in ``where``), so that no gradient becomes NaN; invalid pixels are NaN
    in the outputs.
    """
    xp = namespace(x, y)
    ax, ay, az = cam._up_axes()
    rx, ry, rz, valid = cam._unproject_c(x, y)
    # The kernels' rays are unit to their conditioning, not to rounding (the FOV model as
    # ω → 0 with pixels 1e5 focal lengths out: 6e-8 off); the tangent below and the
    # models' differentials take unit rays, so they are normalised here, once.
    n2 = rx * rx + ry * ry + rz * rz
    inv = 1.0 / xp.sqrt(xp.where(n2 > 0, n2, 1.0))
    rx, ry, rz = rx * inv, ry * inv, rz * inv
    # ‖r × a‖ = sin(angle to the zenith): computed from the cross product (precise near
    # the zenith), used for the latitude and the validity.
    dot = rx * ax + ry * ay + rz * az
    c1 = ry * az - rz * ay
    c2 = rz * ax - rx * az
    c3 = rx * ay - ry * ax
    sine = xp.sqrt(c1 * c1 + c2 * c2 + c3 * c3)
    latitude = xp.atan2(dot, sine)
    valid = valid & (sine > ZENITH_TOLERANCE) & xp.isfinite(latitude)
    # Unit tangent toward the zenith, t̂ = (a − (a·r) r) / ‖r × a‖.
    inv = 1.0 / xp.where(valid, sine, 1.0)
    tx = (ax - dot * rx) * inv
    ty = (ay - dot * ry) * inv
    tz = (az - dot * rz) * inv
    if method == "closed_form":
        dx, dy = cam._differential_c(x, y, rx, ry, rz, tx, ty, tz)
    else:
        h = FINITE_DIFFERENCE_STEP
        # Project to the representatives nearest the pixel (periodic coordinates).
        xf, yf, valid_f = cam._project_near_c(x, y, rx + h * tx, ry + h * ty, rz + h * tz)
        xb, yb, valid_b = cam._project_near_c(x, y, rx - h * tx, ry - h * ty, rz - h * tz)
        dx, dy = xf - xb, yf - yb
        valid = valid & valid_f & valid_b
    norm = xp.sqrt(dx * dx + dy * dy)
    valid = valid & (norm > 0) & xp.isfinite(norm)
    inv = 1.0 / xp.where(valid, norm, 1.0)
    ux = xp.where(valid, dx * inv, xp.nan)
    uy = xp.where(valid, dy * inv, xp.nan)
    return ux, uy, xp.where(valid, latitude, xp.nan), valid


# -- the generic route: batches and every array namespace --------------------------------

#: Pixels (over the whole batch) per block of the generic route (bounds its temporaries).
_GENERIC_BLOCK = 1 << 20


def _generic_dtype(cam: Camera, dtype: Any) -> Any:
    """The namespace's float dtype of the output: ``dtype``, or the parameters' dtype."""
    return cam.dtype if dtype is None else namespace_float_dtype(cam.xp, dtype)


def _field_any(cam: Camera, method: str, dtype: Any) -> PerspectiveField:
    """``perspective_field`` of a batch or of a camera whose parameters are arrays.

    The field kernel over the pixel grid, in blocks of rows, in the parameters' namespace
    and on their device; shape ``batch_shape + (H, W)``.
    """
    xp = cam.xp
    dt = _generic_dtype(cam, dtype)
    device = cam.device
    kernel = cam._for_kernels(xp, dt, device)
    h, w = cam.height, cam.width
    batch = cam.batch_shape
    b = batch[0] if batch else 1
    xs = xp.arange(w, dtype=dt, device=device) + 0.5
    parts: list[tuple[Any, Any, Any, Any]] = []
    with np.errstate(all="ignore"):
        for i0, i1 in row_blocks(h, w, _GENERIC_BLOCK // b):
            ys = xp.arange(i0, i1, dtype=dt, device=device) + 0.5
            n = (i1 - i0) * w
            x = xp.reshape(xp.broadcast_to(xs[None, :], (i1 - i0, w)), (n,))
            y = xp.reshape(xp.broadcast_to(ys[:, None], (i1 - i0, w)), (n,))
            if batch:
                x, y = x[None, :], y[None, :]
            outs = field_kernel(kernel, x, y, method)
            parts.append(tuple(xp.broadcast_to(o, (*batch, n)) for o in outs))
    ux, uy, latitude, valid = (xp.concat([p[k] for p in parts], axis=-1) for k in range(4))
    if ux.dtype != dt:  # float64 parameters, float32 asked: computed in float64, stored
        ux, uy, latitude = (xp.astype(v, dt) for v in (ux, uy, latitude))
    shape = (*batch, h, w)
    up = xp.stack([xp.reshape(ux, shape), xp.reshape(uy, shape)], axis=-1)
    return PerspectiveField.unchecked(up, xp.reshape(latitude, shape), xp.reshape(valid, shape))


def _at_any(cam: Camera, xy: object, method: str) -> PerspectiveField:
    """``perspective_at`` on the generic route (``Camera._kernel_input`` broadcasting)."""
    k = cam._kernel_input(xy, 2, "xy")
    xp = k.xp
    x, y = k.components
    inside = (xp.abs(x) <= COORDINATE_LIMIT) & (xp.abs(y) <= COORDINATE_LIMIT)
    with np.errstate(all="ignore"):
        ux, uy, latitude, valid = field_kernel(
            k.camera, xp.where(inside, x, 0.0), xp.where(inside, y, 0.0), method
        )
        valid = valid & inside
        full = xp.broadcast_arrays(ux, uy, latitude, valid)
        ux, uy, latitude = (xp.where(full[3], v, xp.nan) for v in full[:3])
    up = xp.reshape(xp.stack([ux, uy], axis=-1), (*k.shape, 2))
    return PerspectiveField.unchecked(
        up, xp.reshape(latitude, k.shape), xp.reshape(full[3], k.shape)
    )
