"""Views of equirectangular panoramas: what any camera sees of a 360° × 180° image.

Rendering is how the paper's training data is made: a camera with known roll, pitch and
intrinsics looks into a 360° × 180° panorama; the view and ``perspective_field(camera)``
form an exact (image, field) pair.

Geometry (``docs/conventions.md``, ``pfields.cameras.rotation``): world x right, y down
(along gravity), z forward. ``R = camera_from_world(roll, pitch, yaw)`` takes world directions
to camera directions, so a view pixel with unit camera ray ``r`` looks along the world
direction ``d = Rᵀ r``, whose panorama longitude is ``atan2(dx, dz)`` and latitude
``asin(−dy)``. The panorama is
[`pfields.Equirectangular.panorama`][pfields.cameras.Equirectangular.panorama] ``(W, H)``:
column 0 starts at longitude −π, row 0 at the zenith, so ``d`` lands at
``x = W/2 + W·lon/2π``, ``y = H/2 − H·lat/π`` (pixel centres at ``+0.5``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from collections.abc import Iterator, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._blocks import row_blocks
from .._checks import check_bool, check_finite
from .._opencv import opencv
from ..cameras import (
    Camera,
    camera_from_dict,
    camera_from_world,
    check_camera,
    dict_from_camera,
)
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError
from ._remap import (
    MIN_HEIGHT,
    POLE_PAD,
    STRIP_ROWS,
    caller_level,
    check_fill,
    check_panorama,
    check_shape,
    interpolation_flag,
    pole_strips,
    readonly,
    remap_channels,
    strip_layout,
)

__all__ = ["POLE_PAD", "RenderMaps", "View", "render", "render_maps"]

Interpolation = Literal["nearest", "linear", "cubic"]
FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]

#: View pixels per block while building maps (bounds float64 temporaries).
_BLOCK = 1 << 15


def _row_blocks(height: int, width: int) -> Iterator[tuple[int, int]]:
    """``(i0, i1)`` row ranges of about ``_BLOCK`` pixels (the map builders' blocks)."""
    return row_blocks(height, width, _BLOCK)


@dataclasses.dataclass(frozen=True)
class View:
    """What a camera sees of a panorama.

    Attributes
    ----------
    image : ndarray, shape (h, w) or (h, w, C)
        The view, same dtype and channel layout as the panorama; ``(B, h, w[, C])``, one
        view per camera, for a batch of ``B`` cameras.
    valid : ndarray of bool, shape (h, w)
        Pixels the camera can see (its model unprojects them) and whose value is finite
        (a float panorama's NaN or infinite samples within the interpolation kernel's
        reach make a pixel invalid). Other pixels hold the fill value (NaN for float
        images, 0 for integers, by default). ``(B, h, w)`` for a batch.
    """

    image: NDArray[Any]
    valid: BoolArray

    def as_dict(self) -> dict[str, NDArray[Any]]:
        """``{"image": ..., "valid": ...}`` (the arrays themselves, not copies)."""
        return {"image": self.image, "valid": self.valid}


@dataclasses.dataclass(frozen=True, eq=False)
class RenderMaps:
    """Reusable lookup tables from view pixels to panorama (or source image) pixels.

    Build with [`render_maps`][pfields.panorama.views.render_maps] (a camera's view of
    panoramas) or [`reproject_maps`][pfields.panorama.reprojection.reproject_maps] (one
    camera's image seen by another camera with the same centre); apply to any image of
    ``panorama_shape`` with
    [`apply`][pfields.panorama.views.RenderMaps.apply]. Building the tables is most of the cost of a
    new view; applying them is
    one ``cv2.remap``.

    Attributes
    ----------
    map_x, map_y : ndarray of float32, shape (h, w)
        Panorama pixel coordinates (pfields convention, centres at ``+0.5``) that each
        view pixel samples: ``map_x`` in ``[0, W]`` (longitude −π to π), ``map_y`` in
        ``[0, H]`` (zenith to nadir). NaN where ``valid`` is False. ``(B, h, w)`` for a
        batch (see ``items``). Derived on first access from the tables ``apply`` remaps
        with (OpenCV's, centres at integers: ``map_x = map1 + 0.5``, exact in float32
        from 0.5 px on, within 3·10⁻⁸ px below) and cached: maps that are only applied
        never build them.
    valid : ndarray of bool, shape (h, w)
        View pixels the camera can unproject (``(B, h, w)`` for a batch).
    panorama_shape : (int, int)
        ``(H, W)`` of the panoramas (or source images) the tables are for.
    camera : Camera
        The view's camera.
    yaw : float
        Longitude of the optical axis, radians (0 for reprojection maps).
    fixed_point : bool
        Whether ``apply`` remaps linear and cubic interpolation through OpenCV's
        fixed-point tables (``CV_16SC2`` positions plus 1/32-pixel fractions; see
        [`render_maps`][pfields.panorama.views.render_maps]).
    source_camera : Camera or None
        The camera of the source images of reprojection maps
        ([`reproject_maps`][pfields.panorama.reprojection.reproject_maps]; their ``map_x,
        map_y`` are pixels of its images, and the border is replicated instead of
        wrapped); None for panorama maps.
    items : tuple of RenderMaps
        The maps of each camera of a batch, ``()`` for one camera. The maps of a batch of
        ``B`` cameras (``camera.batch_shape == (B,)``, or a batch ``source_camera``) hold
        ``map_x, map_y, valid`` of shape ``(B, h, w)``, the items' stacked; ``apply``
        remaps with each item in turn (OpenCV's remap takes one image at a time).
    """

    valid: BoolArray
    panorama_shape: tuple[int, int]
    camera: Camera
    yaw: float
    fixed_point: bool
    _cv_x: NDArray[np.float32] = dataclasses.field(repr=False)
    _cv_y: NDArray[np.float32] = dataclasses.field(repr=False)
    _polar_index: NDArray[np.intp] = dataclasses.field(repr=False)
    _polar_x: NDArray[np.float32] = dataclasses.field(repr=False)
    _polar_y: NDArray[np.float32] = dataclasses.field(repr=False)
    #: Fixed-point tables (positions CV_16SC2, fractions uint16) of the main and polar
    #: remaps, when ``fixed_point``.
    _fixed: tuple[NDArray[Any], ...] | None = dataclasses.field(repr=False, default=None)
    source_camera: Camera | None = None
    items: tuple[RenderMaps, ...] = dataclasses.field(repr=False, default=())

    @functools.cached_property
    def map_x(self) -> NDArray[np.float32]:
        """Source x of each view pixel, pfields' convention, NaN where invalid (cached)."""
        return self._pfields_table("x")

    @functools.cached_property
    def map_y(self) -> NDArray[np.float32]:
        """Source y of each view pixel, pfields' convention, NaN where invalid (cached)."""
        return self._pfields_table("y")

    def _pfields_table(self, axis: Literal["x", "y"]) -> NDArray[np.float32]:
        """``map_x`` or ``map_y``: OpenCV's table + 0.5 (the items' stacked for a batch)."""
        if self.items:
            return readonly(np.stack([getattr(m, f"map_{axis}") for m in self.items]))
        out = (self._cv_x if axis == "x" else self._cv_y) + np.float32(OPENCV_OFFSET)
        if not self.valid.all():
            np.copyto(out, np.float32(np.nan), where=~self.valid)
        return readonly(out)

    def apply(
        self,
        panorama: NDArray[Any],
        *,
        interpolation: Interpolation = "linear",
        fill: float | None = None,
    ) -> View:
        """Render the view of ``panorama`` these tables describe.

        Parameters
        ----------
        panorama : ndarray, shape (H, W) or (H, W, C)
            Equirectangular panorama of ``panorama_shape``; uint8, uint16, float32 or
            float64, any number of channels. For the reprojection maps of a batch
            ``source_camera`` of ``B`` cameras, one image per camera, ``(B, H, W[, C])``.
        interpolation : {"nearest", "linear", "cubic"}, optional
            Resampling kernel (OpenCV's; cubic is Keys' with ``a = −0.75``).
        fill : float, optional
            Value of pixels the camera cannot see (and of pixels whose samples are not
            finite); default NaN for float panoramas and 0 for integer ones. It must be
            representable in the panorama's dtype (a whole number in range for integers,
            at most ``3.4e38`` in magnitude for float32).

        Returns
        -------
        View
            ``(image (h, w[, C]), valid (h, w))``; for the maps of a batch, ``image (B, h,
            w[, C])`` and ``valid (B, h, w)``, item ``i`` what ``items[i].apply`` gives
            (one remap per item, in turn).
        """
        if self.items:
            return self._apply_items(panorama, interpolation, fill)
        name = "panorama" if self.source_camera is None else "image"
        pano = check_panorama(panorama, name, MIN_HEIGHT if self.source_camera is None else 1)
        if pano.shape[:2] != self.panorama_shape:
            raise InvalidInputError(
                f"{name} must have shape {self.panorama_shape} (+ channels) for these maps; "
                f"got {pano.shape}"
            )
        flag = interpolation_flag(interpolation)
        fill_value = check_fill(fill, pano.dtype)
        image = self._remap(pano, flag, fill_value)
        valid = self.valid
        if image.dtype.kind == "f":
            # A NaN or infinite sample of the panorama (or one within the kernel's reach)
            # makes the pixel undefined: invalid, holding the fill value like the pixels
            # the camera cannot see — never valid and NaN.
            finite = np.isfinite(image) if image.ndim == 2 else np.isfinite(image).all(axis=2)
            if not finite[valid].all():
                valid = readonly(valid & finite)
                image[~valid] = fill_value
        return View(image, valid)

    def _apply_items(
        self, panorama: object, interpolation: Interpolation, fill: float | None
    ) -> View:
        """``apply`` of the maps of a batch: each item's maps in turn (one remap each)."""
        source = self.source_camera
        if source is not None and source.batch_shape:  # one image per source camera
            b = len(self.items)
            expected = f"({b}, {self.panorama_shape[0]}, {self.panorama_shape[1]}[, C])"
            if not isinstance(panorama, np.ndarray):
                raise InvalidTypeError(
                    f"image must be a numpy array {expected}, one image per source camera; "
                    f"got {type(panorama).__name__}"
                )
            if panorama.shape[:1] != (b,):
                raise InvalidInputError(
                    f"image must hold one image per source camera, shape {expected}; got "
                    f"{panorama.shape}"
                )
            images = [panorama[i] for i in range(b)]
        else:
            images = [panorama] * len(self.items)
        views = [
            maps.apply(image, interpolation=interpolation, fill=fill)
            for maps, image in zip(self.items, images, strict=True)
        ]
        return View(np.stack([v.image for v in views]), self.valid)

    def _remap(self, pano: NDArray[Any], flag: int, fill_value: float) -> NDArray[Any]:
        main: tuple[NDArray[Any], NDArray[Any]] = (self._cv_x, self._cv_y)
        strips: tuple[NDArray[Any], NDArray[Any]] = (self._polar_x, self._polar_y)
        if self._fixed is not None and flag != interpolation_flag("nearest"):
            main, strips = (self._fixed[0], self._fixed[1]), (self._fixed[2], self._fixed[3])
        cv2 = opencv()
        border = cv2.BORDER_WRAP if self.source_camera is None else cv2.BORDER_REPLICATE
        image = np.ascontiguousarray(remap_channels(pano, *main, flag, border))
        count = self._polar_index.size
        if count:
            # Samples within 1.5 rows of a pole come from two small strips: the rows
            # next to the pole plus the rows reflected across it (see pole_strips).
            polar = remap_channels(pole_strips(pano), *strips, flag, border)
            flat = image.reshape(image.shape[0] * image.shape[1], -1)
            flat[self._polar_index] = polar.reshape(-1, flat.shape[1])[:count]
        if not self.valid.all():
            image[~self.valid] = fill_value
        return image


def render_maps(
    camera: Camera, panorama_shape: Sequence[int], *, yaw: float = 0.0, fixed_point: bool = False
) -> RenderMaps:
    """Lookup tables for rendering ``camera``'s view of panoramas of one size.

    Parameters
    ----------
    camera : Camera
        Any pfields camera (pinhole, unified, equirectangular, warped); its roll and pitch
        orient the view. A batch of ``B`` cameras gives the maps of each (``items``),
        built one camera after the other, and their arrays stacked, ``(B, h, w)``; a
        camera whose parameters are arrays (torch tensors) is read from its host copy
        (maps have no gradient).
    panorama_shape : (int, int)
        ``(H, W)`` of the panoramas (``pano.shape[:2]``).
    yaw : float, optional
        Longitude of the optical axis in radians; ``> 0`` turns right (toward world +x).
        The same for every camera of a batch.
    fixed_point : bool, optional
        Also convert the tables to OpenCV's fixed-point form (``cv2.convertMaps`` to
        ``CV_16SC2``), which ``apply`` then uses for linear and cubic interpolation:
        ~1.5× faster remaps of the same maps for an extra conversion when the maps are
        built (worth it for maps applied to several panoramas). Sample positions are
        rounded to 1/32 pixel, at most 1/64 pixel off in each axis (float maps in
        OpenCV 5 interpolate float panoramas at the exact position); nearest-neighbour
        interpolation keeps the float tables.

    Returns
    -------
    RenderMaps
        Reusable with [`RenderMaps.apply`][pfields.panorama.views.RenderMaps.apply].

    Notes
    -----
    For each view pixel centre ``p``: ``r = camera.unproject(p)``, ``d = Rᵀ r`` with
    ``R = camera_from_world(roll, pitch, yaw)``, then ``lon = atan2(dx, dz)``,
    ``lat = atan2(−dy, √(dx² + dz²))`` and the panorama position
    ``(W/2 + W·lon/2π, H/2 − H·lat/π)``. Everything is computed in float64 and rounded
    once to float32: at ``x ≈ 2¹⁴`` the rounding is ``< 10⁻³`` px. OpenCV then quantises
    the interpolation weights to 1/32 px (at most 1/64 px off; OpenCV 5 keeps exact
    weights for float32 images).
    """
    cam = check_camera(camera)
    shape = check_shape(panorama_shape)
    yaw_value = check_finite("yaw", yaw)
    fixed_point = check_bool("fixed_point", fixed_point)
    if cam.batch_shape:
        items = [render_maps(c, shape, yaw=yaw_value, fixed_point=fixed_point) for c in cam]
        return batch_maps(items, cam, yaw_value, fixed_point)
    cam = host_camera(cam)
    height, width = shape
    if width != 2 * height:
        warnings.warn(
            f"the panorama is {width}×{height} pixels, not 2:1: an equirectangular panorama "
            f"spans 360° × 180°, so its pixels are {360 / width:.4g}° wide and "
            f"{180 / height:.4g}° high here; the view is rendered as if it were 360° × 180° "
            f"(resize it to {2 * height}×{height} if it is a crop or a stretched image)",
            UserWarning,
            stacklevel=caller_level(),
        )
    rotation = camera_from_world(cam.roll, cam.pitch, yaw_value)
    h, w = cam.height, cam.width
    # OpenCV's tables (pixel centres at integers) are the only ones built (map_x, map_y
    # derive from them when read)
    cv_x = np.empty((h, w), dtype=np.float32)
    cv_y = np.empty((h, w), dtype=np.float32)
    valid = np.ones((h, w), dtype=bool)
    half = np.float32(OPENCV_OFFSET)
    for i0, i1 in _row_blocks(h, w):
        dx, dy, dz, ok = cam._world_directions(rotation, i0, i1)
        # float64 throughout; the stores into float32 are the only roundings (the half
        # pixel is taken off in float32: exact from 0.5 px on).
        x = np.arctan2(dx, dz)
        x *= width / (2.0 * math.pi)
        x += width / 2.0
        y = np.arctan2(-dy, np.sqrt(dx * dx + dz * dz))
        y *= -height / math.pi
        y += height / 2.0
        np.subtract(x.astype(np.float32), half, out=cv_x[i0:i1])
        np.subtract(y.astype(np.float32), half, out=cv_y[i0:i1])
        if ok is not None:
            valid[i0:i1] = ok
    if not valid.all():
        invalid = ~valid
        cv_x[invalid] = 0.0
        cv_y[invalid] = 1.0
    # Interior samples (every tap, even cubic's rows y−1 … y+2, inside the panorama) are
    # remapped from the panorama itself; the rest from the pole strips.
    top = cv_y < 1.0
    bottom = cv_y >= height - 2.0
    polar_index = np.flatnonzero(top | bottom)
    strip_y = np.where(
        top.ravel()[polar_index],
        cv_y.ravel()[polar_index] + np.float32(POLE_PAD),
        cv_y.ravel()[polar_index] + np.float32(2 * (STRIP_ROWS + POLE_PAD) - POLE_PAD - height),
    )
    polar_x, polar_y = strip_layout(cv_x.ravel()[polar_index], strip_y)
    fixed = None
    if fixed_point:
        fixed = tuple(readonly(a) for a in (*_fixed(cv_x, cv_y), *_fixed(polar_x, polar_y)))
    return RenderMaps(
        valid=readonly(valid),
        panorama_shape=shape,
        camera=cam,
        yaw=yaw_value,
        fixed_point=bool(fixed_point),
        _cv_x=readonly(cv_x),
        _cv_y=readonly(cv_y),
        _polar_index=readonly(polar_index),
        _polar_x=readonly(polar_x),
        _polar_y=readonly(polar_y),
        _fixed=fixed,
    )


def _fixed(
    map_x: NDArray[np.float32], map_y: NDArray[np.float32]
) -> tuple[NDArray[Any], NDArray[Any]]:
    """OpenCV's fixed-point remap tables: integer positions and 1/32-pixel fractions."""
    cv2 = opencv()
    if map_x.size == 0:
        return np.zeros((*map_x.shape, 2), np.int16), np.zeros(map_x.shape, np.uint16)
    xy, fraction = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=False)
    return np.asarray(xy), np.asarray(fraction)


def render(
    panorama: NDArray[Any],
    camera: Camera,
    *,
    yaw: float = 0.0,
    interpolation: Interpolation = "linear",
    fill: float | None = None,
) -> View:
    """The view a camera sees of an equirectangular panorama.

    Parameters
    ----------
    panorama : ndarray, shape (H, W) or (H, W, C)
        360° × 180° equirectangular image
        ([`pfields.Equirectangular.panorama`][pfields.cameras.Equirectangular.panorama]:
        column 0 at longitude −π, row 0 at the zenith); uint8, uint16, float32 or
        float64, any number of channels; ``H ≥ 4`` and ``W = 2H`` (another shape is
        rendered as if it spanned 360° × 180°, with a ``UserWarning``). NaN or infinite
        samples give invalid pixels (below).
    camera : Camera
        Any pfields camera (every registered model, including [`pfields.Warped`][pfields.Warped]);
        the view has its size, roll and pitch. A batch of ``B`` cameras gives ``B`` views
        of the panorama, rendered one after the other (OpenCV's remap takes one image at
        a time): ``image (B, h, w[, C])``, ``valid (B, h, w)``, item ``i`` the view of
        ``camera[i]``.
    yaw : float, optional
        Longitude of the optical axis in radians; ``> 0`` turns right (toward world +x).
    interpolation : {"nearest", "linear", "cubic"}, optional
        Resampling kernel.
    fill : float, optional
        Value of pixels the camera cannot see (outside a fisheye's image circle, beyond
        the unified model's fold); default NaN for float panoramas, 0 for integer ones.

    Returns
    -------
    View
        ``image`` has shape ``(h, w)`` or ``(h, w, C)``
        and the panorama's dtype; ``valid (h, w)`` marks the pixels the camera sees.
        ``perspective_field(camera)`` is the exact field of ``image``.

    Notes
    -----
    Longitude wraps (``cv2.BORDER_WRAP`` across the seam). At the poles, rows above the
    top (below the bottom) are the panorama's first (last) rows reflected across the
    pole, i.e. shifted by half a turn of longitude, so interpolation is continuous
    through the zenith and nadir (exact for even ``W``; odd ``W`` is off by half a column
    in those rows). Only samples within 1.5 rows of a pole use them: they are remapped
    from two small strips, the rest straight from the panorama (no copy of it).
    See [`render_maps`][pfields.panorama.views.render_maps] for the maps and their precision; to
    render many panoramas
    of one size from one camera, build the maps once.

    Examples
    --------
    >>> import pfields as pf
    >>> pano = pf.synthetic_panorama(256, 128)
    >>> cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=70, roll_deg=12, pitch_deg=20)
    >>> view = pf.render(pano, cam, yaw=0.8)
    >>> view.image.shape, view.image.dtype, bool(view.valid.all())
    ((48, 64, 3), dtype('uint8'), True)
    """
    pano = check_panorama(panorama)
    maps = render_maps(camera, pano.shape[:2], yaw=yaw)
    return maps.apply(pano, interpolation=interpolation, fill=fill)


# -- batches -------------------------------------------------------------------------------


def host_camera(camera: Camera) -> Camera:
    """One camera with plain (number) parameters: ``camera`` itself, or its host copy.

    A camera whose parameters are 0-d arrays (torch tensors) becomes the camera of their
    values (the maps are NumPy tables; they have no gradient).
    """
    if camera._plain:
        return camera
    return camera_from_dict(dict_from_camera(camera))


def batch_maps(
    items: list[RenderMaps],
    camera: Camera,
    yaw: float,
    fixed_point: bool,
    source_camera: Camera | None = None,
) -> RenderMaps:
    """The maps of a batch: the items' maps, and their arrays stacked ``(B, h, w)``.

    ``valid`` is stacked here, ``map_x, map_y`` when first read.
    """
    first = items[0]
    empty = readonly(np.zeros((0, 0), dtype=np.float32))
    return RenderMaps(
        valid=readonly(np.stack([m.valid for m in items])),
        panorama_shape=first.panorama_shape,
        camera=camera,
        yaw=yaw,
        fixed_point=fixed_point,
        _cv_x=empty,
        _cv_y=empty,
        _polar_index=readonly(np.zeros(0, dtype=np.intp)),
        _polar_x=empty,
        _polar_y=empty,
        source_camera=source_camera,
        items=tuple(items),
    )
