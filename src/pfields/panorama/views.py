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
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._blocks import row_blocks
from .._checks import IMAGE_DTYPES, check_bool, check_finite, check_size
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

__all__ = ["POLE_PAD", "RenderMaps", "View", "render", "render_maps"]

Interpolation = Literal["nearest", "linear", "cubic"]
FloatArray = NDArray[np.floating[Any]]
BoolArray = NDArray[np.bool_]

#: Rows reflected across each pole for samples near it; two rows cover the four taps of
#: cubic interpolation.
POLE_PAD = 2
#: Rows of the panorama itself in each pole strip (the taps of samples within them).
_STRIP_ROWS = 4
#: Samples per row of the pole-strip remap (OpenCV limits image sides to 2¹⁵ − 1).
_STRIP_WIDTH = 4096
#: View pixels per block while building maps (bounds float64 temporaries).
_BLOCK = 1 << 15
#: OpenCV's remap addresses the source with 16-bit integers.
_MAX_SIDE = 32767 - 2 * POLE_PAD
#: The pole strips need four rows of panorama.
_MIN_HEIGHT = _STRIP_ROWS
_INTERPOLATIONS = ("nearest", "linear", "cubic")
#: How error messages name the array whose shape to pass.
_SHORT = {"panorama": "pano"}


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
            return _readonly(np.stack([getattr(m, f"map_{axis}") for m in self.items]))
        out = (self._cv_x if axis == "x" else self._cv_y) + np.float32(OPENCV_OFFSET)
        if not self.valid.all():
            np.copyto(out, np.float32(np.nan), where=~self.valid)
        return _readonly(out)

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
        pano = _check_panorama(panorama, name, _MIN_HEIGHT if self.source_camera is None else 1)
        if pano.shape[:2] != self.panorama_shape:
            raise InvalidInputError(
                f"{name} must have shape {self.panorama_shape} (+ channels) for these maps; "
                f"got {pano.shape}"
            )
        flag = _interpolation_flag(interpolation)
        fill_value = _fill_value(fill, pano.dtype)
        image = self._remap(pano, flag, fill_value)
        valid = self.valid
        if image.dtype.kind == "f":
            # A NaN or infinite sample of the panorama (or one within the kernel's reach)
            # makes the pixel undefined: invalid, holding the fill value like the pixels
            # the camera cannot see — never valid and NaN.
            finite = np.isfinite(image) if image.ndim == 2 else np.isfinite(image).all(axis=2)
            if not finite[valid].all():
                valid = _readonly(valid & finite)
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
        if self._fixed is not None and flag != _interpolation_flag("nearest"):
            main, strips = (self._fixed[0], self._fixed[1]), (self._fixed[2], self._fixed[3])
        cv2 = opencv()
        border = cv2.BORDER_WRAP if self.source_camera is None else cv2.BORDER_REPLICATE
        image = np.ascontiguousarray(_remap_channels(pano, *main, flag, border))
        count = self._polar_index.size
        if count:
            # Samples within 1.5 rows of a pole come from two small strips: the rows
            # next to the pole plus the rows reflected across it (see _pole_strips).
            polar = _remap_channels(_pole_strips(pano), *strips, flag, border)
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
    shape = _check_shape(panorama_shape)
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
            stacklevel=_caller_level(),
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
        cv_y.ravel()[polar_index] + np.float32(2 * (_STRIP_ROWS + POLE_PAD) - POLE_PAD - height),
    )
    polar_x, polar_y = _strip_layout(cv_x.ravel()[polar_index], strip_y)
    fixed = None
    if fixed_point:
        fixed = tuple(_readonly(a) for a in (*_fixed(cv_x, cv_y), *_fixed(polar_x, polar_y)))
    return RenderMaps(
        valid=_readonly(valid),
        panorama_shape=shape,
        camera=cam,
        yaw=yaw_value,
        fixed_point=bool(fixed_point),
        _cv_x=_readonly(cv_x),
        _cv_y=_readonly(cv_y),
        _polar_index=_readonly(polar_index),
        _polar_x=_readonly(polar_x),
        _polar_y=_readonly(polar_y),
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
    pano = _check_panorama(panorama)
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
    empty = _readonly(np.zeros((0, 0), dtype=np.float32))
    return RenderMaps(
        valid=_readonly(np.stack([m.valid for m in items])),
        panorama_shape=first.panorama_shape,
        camera=camera,
        yaw=yaw,
        fixed_point=fixed_point,
        _cv_x=empty,
        _cv_y=empty,
        _polar_index=_readonly(np.zeros(0, dtype=np.intp)),
        _polar_x=empty,
        _polar_y=empty,
        source_camera=source_camera,
        items=tuple(items),
    )


# -- validation and helpers -------------------------------------------------------------


def _caller_level() -> int:
    """The ``stacklevel`` naming the first frame outside pfields (the user's call)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith("pfields."):
        frame, level = frame.f_back, level + 1  # type: ignore[assignment]
    return level


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _check_shape(
    shape: Sequence[int], name: str = "panorama", min_height: int = _MIN_HEIGHT
) -> tuple[int, int]:
    try:
        values = tuple(shape)
    except TypeError as error:
        raise InvalidTypeError(
            f"{name}_shape must be (H, W); got {type(shape).__name__}"
        ) from error
    if len(values) != 2:
        raise InvalidInputError(
            f"{name}_shape must be (H, W) — pass {_SHORT.get(name, name)}.shape[:2]; got {values!r}"
        )
    h = check_size(f"{name} height", values[0])
    w = check_size(f"{name} width", values[1])
    min_width = min(2, min_height)
    if w < min_width or h < min_height or max(h, w) > _MAX_SIDE:
        raise InvalidInputError(
            f"{name} height must lie in [{min_height}, {_MAX_SIDE}] and width in "
            f"[{min_width}, {_MAX_SIDE}] pixels (OpenCV remap); got (H, W) = {(h, w)}"
        )
    return h, w


def _check_panorama(
    panorama: object, name: str = "panorama", min_height: int = _MIN_HEIGHT
) -> NDArray[Any]:
    if not isinstance(panorama, np.ndarray) or isinstance(panorama, np.ma.MaskedArray):
        kind = "a numpy masked array" if isinstance(panorama, np.ndarray) else None
        raise InvalidTypeError(
            f"{name} must be a numpy array (H, W[, C]), not a masked one: pass "
            f"{name}.filled(value); got {kind or type(panorama).__name__}"
        )
    if panorama.dtype not in IMAGE_DTYPES:
        raise InvalidTypeError(
            f"{name} must be uint8, uint16, float32 or float64; got {panorama.dtype}"
        )
    if panorama.ndim not in (2, 3) or (panorama.ndim == 3 and panorama.shape[2] == 0):
        raise InvalidInputError(f"{name} must have shape (H, W) or (H, W, C); got {panorama.shape}")
    _check_shape(panorama.shape[:2], name, min_height)
    return panorama


def _interpolation_flag(interpolation: object) -> int:
    cv2 = opencv()
    flags = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC}
    if not isinstance(interpolation, str) or interpolation not in flags:
        raise InvalidInputError(
            f"interpolation must be one of {_INTERPOLATIONS}; got {interpolation!r}"
        )
    return int(flags[str(interpolation)])


def _fill_value(fill: object, dtype: np.dtype[Any]) -> float:
    if fill is None:
        return math.nan if dtype.kind == "f" else 0.0
    if dtype.kind == "f" and isinstance(fill, float | np.floating) and math.isnan(fill):
        return math.nan
    value = check_finite("fill", fill)
    if dtype.kind == "u":
        top = np.iinfo(dtype).max
        if not (0 <= value <= top and value.is_integer()):
            raise InvalidInputError(
                f"fill must be a whole number in [0, {top}] for a {dtype} panorama; got {value:g}"
            )
    elif not abs(value) <= float(np.finfo(dtype).max):
        # float32 rounds values above its range to inf (fill=1e300 wrote inf pixels).
        raise InvalidInputError(
            f"fill must be representable in the image's {dtype}: finite and at most "
            f"{float(np.finfo(dtype).max):.8g} in magnitude (or NaN); got {value:g}"
        )
    return value


def _pole_strips(pano: NDArray[Any]) -> NDArray[Any]:
    """The rows around both poles, ``(2·(POLE_PAD + _STRIP_ROWS), W[, C])``.

    Top strip: rows −2, −1 (rows 1, 0 reflected across the zenith, i.e. shifted by half a
    turn of longitude), then rows 0 … 3. Bottom strip: rows H−4 … H−1, then H, H+1 (rows
    H−1, H−2 reflected across the nadir). A sample at OpenCV row ``y`` near the zenith is at
    strip row ``y + 2``; near the nadir at ``y − (H − 4) + 6``.
    """
    shift = pano.shape[1] // 2
    top = np.roll(pano[POLE_PAD - 1 :: -1], shift, axis=1)
    bottom = np.roll(pano[: -POLE_PAD - 1 : -1], shift, axis=1)
    return np.ascontiguousarray(
        np.concatenate([top, pano[:_STRIP_ROWS], pano[-_STRIP_ROWS:], bottom], axis=0)
    )


def _strip_layout(
    x: NDArray[np.float32], y: NDArray[np.float32]
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Lay out a list of sample positions as remap tables of ``_STRIP_WIDTH`` columns."""
    rows = -(-x.size // _STRIP_WIDTH)
    out_x = np.zeros(rows * _STRIP_WIDTH, dtype=np.float32)
    out_y = np.full(rows * _STRIP_WIDTH, float(POLE_PAD), dtype=np.float32)
    out_x[: x.size] = x
    out_y[: y.size] = y
    return out_x.reshape(rows, _STRIP_WIDTH), out_y.reshape(rows, _STRIP_WIDTH)


def _remap_channels(
    src: NDArray[Any], map_x: NDArray[Any], map_y: NDArray[Any], flag: int, border: int
) -> NDArray[Any]:
    """``cv2.remap`` with ``border`` (longitude wrap for panoramas), any channel count.

    Channels go in groups of at most four. ``map_x, map_y`` are float32 positions or the
    fixed-point pair (``CV_16SC2`` positions, uint16 fractions).
    """
    cv2 = opencv()
    if map_y.size == 0:
        return np.empty(map_y.shape + src.shape[2:], dtype=src.dtype)

    def one(channels: NDArray[Any]) -> NDArray[Any]:
        # Views are at most pfields.limits.MAX_SIZE a side: within what cv2.remap accepts.
        out: NDArray[Any] = cv2.remap(channels, map_x, map_y, flag, borderMode=border)
        return out if out.ndim == channels.ndim else out[..., None]

    if src.ndim == 2 or src.shape[2] <= 4:
        return one(src)
    parts = [one(np.ascontiguousarray(src[..., k : k + 4])) for k in range(0, src.shape[2], 4)]
    return np.concatenate(parts, axis=2)
