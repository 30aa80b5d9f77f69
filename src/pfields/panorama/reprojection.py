"""Reprojection: one camera's image as another camera with the same centre sees it.

Undistortion (a fisheye or Brown–Conrady photo → a pinhole), re-distortion (a pinhole →
any lens) and uprighting (the same lens with roll and pitch 0: the photo straightened) are
one operation: for every target pixel ``p``, the ray ``r_T = T.unproject(p)`` turned into
the source camera's frame, ``r_S = R_S R_Tᵀ r_T`` (``R = camera_from_world(roll, pitch)``
of each camera, the same yaw), lands at the source pixel ``S.project(r_S)``, which is
sampled. Both cameras are used through the model protocol only, so every registered model
(and [`pfields.Warped`][pfields.Warped]) works as source and target.

A target pixel is **valid** where the target unprojects it, the source projects its ray
(before a fold, inside a fisheye's image circle) and the source pixel lies in the source
image, ``[0, W] × [0, H]`` (pixel centres at ``+0.5``; the outermost half pixel is sampled
with the border replicated). Other pixels get the fill value (NaN for float images, 0 for
integer ones, by default) and ``valid = False``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import check_bool, check_size, points
from ..cameras import Camera, IntrinsicCamera, Pinhole, camera_from_world, check_camera
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError
from ._remap import check_shape, readonly
from .views import (
    Interpolation,
    RenderMaps,
    View,
    _fixed,
    _row_blocks,
    batch_maps,
    host_camera,
)

__all__ = ["reproject", "reproject_maps", "reproject_points", "undistorted", "upright"]

FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]


def upright(camera: Camera) -> Camera:
    """The same lens with roll and pitch 0: the camera of the straightened photo.

    Parameters
    ----------
    camera : Camera
        Any pfields camera.

    Returns
    -------
    Camera
        ``camera.replace(roll=0.0, pitch=0.0)``: same model, size and intrinsics, optical
        axis on the horizon, image rows horizontal.

    Examples
    --------
    >>> import pfields as pf
    >>> cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=8, pitch_deg=-15)
    >>> pf.upright(cam).roll, pf.upright(cam).pitch
    (0.0, 0.0)
    """
    return check_camera(camera).replace(roll=0.0, pitch=0.0)


def undistorted(
    camera: Camera,
    *,
    vfov: float | None = None,
    width: int | None = None,
    height: int | None = None,
) -> Pinhole:
    """The pinhole camera of ``camera``'s undistorted image (same orientation).

    Parameters
    ----------
    camera : Camera
        Any pfields camera.
    vfov : float, optional
        Vertical field of view of the pinhole through its centre, radians in ``(0, π)``.
        Default: ``camera``'s focal lengths and principal point (scaled to ``width ×
        height``), as ``cv2.undistort`` keeps ``K``; a camera without focal lengths
        (a [`pfields.Warped`][pfields.Warped]) needs ``vfov``.
    width, height : int, optional
        Size of the undistorted image; default ``camera``'s.

    Returns
    -------
    Pinhole
        Square pixels when ``vfov`` is given (principal point at the image centre).

    Examples
    --------
    >>> import pfields as pf
    >>> fish = pf.KannalaBrandt(640, 480, 300.0, 300.0, 320.0, 240.0, k1=0.02)
    >>> pf.undistorted(fish)
    Pinhole(width=640, height=480, fx=300.0, fy=300.0, cx=320.0, cy=240.0, roll=0.0, pitch=0.0)
    """
    cam = check_camera(camera)
    w = cam.width if width is None else check_size("width", width)
    h = cam.height if height is None else check_size("height", height)
    if vfov is not None:
        return Pinhole.from_fov(w, h, vfov, roll=cam.roll, pitch=cam.pitch)
    if not isinstance(cam, IntrinsicCamera):
        raise InvalidInputError(
            f"camera has no focal lengths ({cam.model} model); give undistorted(camera, vfov=...)"
        )
    sx, sy = w / cam.width, h / cam.height
    return Pinhole(
        w, h, cam.fx * sx, cam.fy * sy, cam.cx * sx, cam.cy * sy, roll=cam.roll, pitch=cam.pitch
    )


def reproject_points(
    xy: ArrayLike, source_camera: Camera, target_camera: Camera
) -> tuple[FloatArray, BoolArray]:
    """Where pixels of ``source_camera``'s image land in ``target_camera``'s image.

    Parameters
    ----------
    xy : array_like, shape (..., 2)
        Pixel positions in the source image (pixel centres at ``+0.5``).
    source_camera, target_camera : Camera
        Cameras with the same centre (any models; their roll and pitch orient them).

    Returns
    -------
    xy : ndarray, shape (..., 2)
        Target pixel positions (float64, or float32 for float32 input); NaN where not
        valid.
    valid : ndarray of bool, shape (...)
        Where the source unprojects the pixel and the target projects its ray. Positions
        outside the target image are returned (and valid): the target camera has no
        bounds here.

    Notes
    -----
    Either camera, or both, may be a batch of ``B`` cameras (paired as in
    [`reproject_maps`][pfields.panorama.reprojection.reproject_maps]); the points then
    broadcast along their first axis (``(B, N, 2)`` each pair its own, ``(1, N, 2)`` or
    ``(2,)`` the same for every pair) and the results have shape ``(B, ...)``, item ``i``
    that of pair ``i`` (computed one pair after the other, on the host).
    """
    source = check_camera(source_camera, "source_camera")
    target = check_camera(target_camera, "target_camera")
    p = points("xy", xy, 2)
    if source.batch_shape or target.batch_shape:
        return _reproject_points_items(p, _item_pairs(source, target))
    source, target = host_camera(source), host_camera(target)
    rotation = _relative_rotation(source, target)
    p64 = p.astype(np.float64, copy=False)
    with np.errstate(all="ignore"):
        rx, ry, rz, ok = source._unproject_c(p64[..., 0], p64[..., 1])
        m = rotation
        tx, ty, tz = (m[k, 0] * rx + m[k, 1] * ry + m[k, 2] * rz for k in range(3))
        x, y, ok_t = target._project_c(tx, ty, tz)
    valid = np.asarray(ok & ok_t & np.isfinite(x) & np.isfinite(y))
    out = np.stack([x, y], axis=-1)
    out[~valid] = np.nan
    dtype = p.dtype if p.dtype == np.float32 else np.float64
    return out.astype(dtype, copy=False), valid


def reproject_maps(
    source_camera: Camera, target_camera: Camera, *, fixed_point: bool = False
) -> RenderMaps:
    """Reusable tables that reproject ``source_camera``'s images to ``target_camera``.

    Parameters
    ----------
    source_camera : Camera
        The camera of the input images (their size is its size).
    target_camera : Camera
        The camera of the output: same centre, any model, size, roll and pitch (e.g.
        [`undistorted`][pfields.panorama.reprojection.undistorted]`(source_camera)` or
        [`upright`][pfields.panorama.reprojection.upright]`(source_camera)`).
        Either camera, or both, may be a batch of ``B`` cameras (two batches pair item
        by item): the maps of each pair are built one after the other and held in
        ``items``, their arrays stacked ``(B, h, w)``; the maps of a batch
        ``source_camera`` apply to ``B`` images ``(B, H, W[, C])``, one per camera.
        Cameras whose parameters are arrays (torch tensors) are read from their host
        copies.
    fixed_point : bool, optional
        Also build OpenCV's fixed-point tables, as in
        [`render_maps`][pfields.panorama.views.render_maps] (faster remaps, positions
        rounded to 1/32 px).

    Returns
    -------
    RenderMaps
        ``map_x, map_y (h, w)``: the source pixel (pfields convention, centres at
        ``+0.5``) each target pixel samples, NaN where ``valid`` is False;
        ``panorama_shape`` is the source image's ``(H, W)``, ``camera`` the target,
        ``source_camera`` the source. ``maps.apply(image)`` reprojects an image.

    Notes
    -----
    Per target pixel centre ``p``: ``r_T = T.unproject(p)``, ``r_S = R_S R_Tᵀ r_T``,
    ``q = S.project(r_S)``; valid where both models accept the pixel and the ray and ``q``
    lies in ``[0, W] × [0, H]``. Computed in float64 in blocks of rows and rounded once to
    float32 (``< 10⁻³`` px below 2¹⁴ px), straight into the tables ``apply`` remaps with
    (OpenCV's, ``q − 0.5``); ``map_x, map_y`` are derived from them when first read.
    OpenCV's ``initUndistortRectifyMap`` computes
    the same tables for a Brown–Conrady source and a pinhole target (its ``R`` is
    ``R_T R_Sᵀ``; its pixel centres are at integers, ``map − 0.5``); pfields' also mark the
    pixels beyond the lens' fold invalid, where OpenCV's are meaningless.

    The undistortion maps (a distortion lens to a pinhole of its own roll and pitch, as
    ``undistorted(source_camera)``) take the lens' fast path: the pinhole's rays are
    projected from their plane directly — for Brown–Conrady one compiled float64 pass
    that writes the tables and the validity when numba is installed (``pfields[fast]``,
    maps of at least 2¹⁹ pixels; docs/backends.md), else OpenCV's own table when OpenCV
    is installed (float64 inside), else NumPy in float32 (``< 10⁻³`` px from the
    float64 route, tested; a radial-only distortion, as Kannala–Brandt's, as one factor
    per pixel from the radius) — with pfields' validity: the fold as a disc of the
    pinhole's plane, and the image's bounds (from the border of the tables when the
    pinhole lies inside the fold's disc, where the lens maps it one-to-one).
    """
    source = check_camera(source_camera, "source_camera")
    target = check_camera(target_camera, "target_camera")
    fixed_point = check_bool("fixed_point", fixed_point)
    if source.batch_shape or target.batch_shape:
        pairs = _item_pairs(source, target)
        items = [reproject_maps(s, t, fixed_point=fixed_point) for s, t in pairs]
        return batch_maps(items, target, 0.0, fixed_point, source)
    source, target = host_camera(source), host_camera(target)
    shape = check_shape((source.height, source.width), "image", 1)
    check_shape((target.height, target.width), "target image", 1)
    h, w = target.height, target.width
    # OpenCV's tables (pixel centres at integers) are the only ones built: ``apply``
    # remaps with them, and map_x, map_y derive from them when read
    cv_x = np.empty((h, w), dtype=np.float32)
    cv_y = np.empty((h, w), dtype=np.float32)
    # the source's own fast path (undistortion maps: a pinhole target), if it has one
    valid = source._pinhole_pixels(target, 0, h, cv_x, cv_y)
    if valid is None:
        valid = _projected_tables(source, target, cv_x, cv_y)
    if not valid.all():
        invalid = ~valid
        for table in (cv_x, cv_y):
            np.copyto(table, np.float32(0.0), where=invalid)
    fixed = None
    if fixed_point:
        fixed = tuple(readonly(a) for a in _fixed(cv_x, cv_y))
    empty = np.zeros((0, 0), dtype=np.float32)
    return RenderMaps(
        valid=readonly(valid),
        panorama_shape=shape,
        camera=target,
        yaw=0.0,
        fixed_point=bool(fixed_point),
        _cv_x=readonly(cv_x),
        _cv_y=readonly(cv_y),
        _polar_index=readonly(np.zeros(0, dtype=np.intp)),
        _polar_x=readonly(empty),
        _polar_y=readonly(empty.copy()),
        _fixed=fixed if fixed is None else (*fixed, empty, empty),
        source_camera=source,
    )


def reproject(
    image: NDArray[Any],
    source_camera: Camera,
    target_camera: Camera,
    *,
    interpolation: Interpolation = "linear",
    fill: float | None = None,
) -> View:
    """``image`` (taken by ``source_camera``) as ``target_camera`` sees it.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, C)
        The source image, ``(H, W) = (source_camera.height, source_camera.width)``; uint8,
        uint16, float32 or float64, any number of channels. ``(B, H, W[, C])``, one image
        per camera, when ``source_camera`` is a batch of ``B``.
    source_camera, target_camera : Camera
        Cameras with the same centre: any models, sizes, rolls and pitches. Undistort with
        ``target_camera = pf.undistorted(source_camera)``, straighten with
        ``pf.upright(source_camera)``. Either or both may be batches (see
        [`reproject_maps`][pfields.panorama.reprojection.reproject_maps]): the ``B``
        images are reprojected one after the other (OpenCV's remap takes one at a time).
    interpolation : {"nearest", "linear", "cubic"}, optional
        Resampling kernel (OpenCV's).
    fill : float, optional
        Value of target pixels the source does not see (beyond a fold, outside its image);
        default NaN for float images, 0 for integer ones.

    Returns
    -------
    View
        ``image (h, w[, C])`` of the target's size and ``image``'s dtype, ``valid (h, w)``
        (``(B, h, w[, C])`` and ``(B, h, w)`` for batches).
        ``perspective_field(target_camera)`` is the exact field of the result.

    Notes
    -----
    To reproject many images of one camera, build
    [`reproject_maps`][pfields.panorama.reprojection.reproject_maps] once and ``apply`` it.

    Examples
    --------
    >>> import numpy as np
    >>> import pfields as pf
    >>> fish = pf.KannalaBrandt.from_degrees(64, 48, vfov_deg=150, roll_deg=10, k1=0.01)
    >>> photo = np.full((48, 64, 3), 200, np.uint8)
    >>> straight = pf.reproject(photo, fish, pf.upright(fish))
    >>> straight.image.shape, straight.image.dtype
    ((48, 64, 3), dtype('uint8'))
    """
    maps = reproject_maps(source_camera, target_camera)
    return maps.apply(image, interpolation=interpolation, fill=fill)


def _reproject_points_items(
    p: FloatArray, pairs: list[tuple[Camera, Camera]]
) -> tuple[FloatArray, BoolArray]:
    """``reproject_points`` of each ``(source, target)`` pair, the points broadcast."""
    b = len(pairs)
    lead = p.shape[:-1]
    if lead and lead[0] not in (1, b):
        raise InvalidInputError(
            f"xy's first axis ({lead[0]}) must be 1 or the batch size {b}: a batch pairs its "
            "cameras with the first axis of the points (shape (B, ..., 2), or (1, ..., 2) "
            "for the same points in every camera)"
        )
    each = [p if not lead else p[i if lead[0] == b else 0] for i in range(b)]
    out = [reproject_points(q, s, t) for q, (s, t) in zip(each, pairs, strict=True)]
    return np.stack([xy for xy, _ in out]), np.stack([ok for _, ok in out])


def _projected_tables(
    source: Camera, target: Camera, cv_x: NDArray[np.float32], cv_y: NDArray[np.float32]
) -> BoolArray:
    """The generic route: every target ray projected by the source, in row blocks.

    Writes OpenCV's tables (the source pixel − 0.5; computed in float64, rounded once to
    float32 and the half pixel taken off there, exactly from 0.5 px on) into ``cv_x,
    cv_y`` and returns where the pixel is valid.
    """
    h, w = cv_x.shape
    # _world_directions(M) returns Mᵀ r_T; with M = R_T R_Sᵀ that is R_S R_Tᵀ r_T = r_S.
    rotation = _relative_rotation(source, target)
    valid = np.empty((h, w), dtype=bool)
    half = np.float32(OPENCV_OFFSET)
    for i0, i1 in _row_blocks(h, w):
        sx, sy, sz, ok_t = target._world_directions(rotation, i0, i1)
        with np.errstate(all="ignore"):
            x, y, ok = source._project_c(sx, sy, sz)
            ok = ok & (x >= 0.0) & (x <= source.width) & (y >= 0.0) & (y <= source.height)
            np.subtract(x.astype(np.float32), half, out=cv_x[i0:i1])
            np.subtract(y.astype(np.float32), half, out=cv_y[i0:i1])
        if ok_t is not None:
            ok &= ok_t
        valid[i0:i1] = ok
    return valid


def _item_pairs(source: Camera, target: Camera) -> list[tuple[Camera, Camera]]:
    """The ``(source, target)`` camera of each item of a reprojection of batches.

    Two batches pair item by item (one size ``B``); a single camera pairs with every
    camera of the other's batch.
    """
    sizes = {c.batch_shape for c in (source, target) if c.batch_shape}
    if len(sizes) > 1:
        raise InvalidInputError(
            "source_camera and target_camera must be batches of one size (or one of them a "
            f"single camera); got batches of {source.batch_shape[0]} and "
            f"{target.batch_shape[0]} cameras"
        )
    sources = list(source) if source.batch_shape else None
    targets = list(target) if target.batch_shape else None
    n = len(sources or targets or ())
    return [
        (source if sources is None else sources[i], target if targets is None else targets[i])
        for i in range(n)
    ]


def _relative_rotation(source: Camera, target: Camera) -> NDArray[np.float64]:
    """``R_T R_Sᵀ``: source-frame rays to target-frame rays (both cameras at yaw 0)."""
    r_source = camera_from_world(source.roll, source.pitch, 0.0)
    r_target = camera_from_world(target.roll, target.pitch, 0.0)
    out: NDArray[np.float64] = r_target @ r_source.T
    return out
