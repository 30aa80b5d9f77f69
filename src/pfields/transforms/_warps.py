"""Transforms that resample: resizes, rotations by any angle and homographies."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._blocks import row_blocks
from .._checks import check_finite, check_homography, check_image_size, check_pair
from .._compiled import Kernels, run_bands
from ..cameras import Camera, wrap_angle
from ..errors import InvalidInputError
from ..fields import PerspectiveField, check_field
from ._base import (
    Size,
    Transform,
    border_values,
    check_input_size,
    cv2_border,
    cv2_interpolation,
    cv2_module,
    opencv_scalar,
    per_channel_chunks,
    require,
    to_opencv,
    translation,
)

__all__ = [
    "MIN_UP_NORM",
    "RESAMPLING_WEIGHT_STEP",
    "Homography",
    "Resize",
    "Rotate",
    "resample_field",
]

#: OpenCV's warps quantise bilinear weights to multiples of 1/32 pixel (``INTER_BITS = 5``):
#: a source position is off by at most half of this step along each axis.
RESAMPLING_WEIGHT_STEP = 1.0 / 32.0
#: Interpolated up vectors shorter than this (before renormalising) mean the neighbours
#: disagree by more than ~120°: the direction is undefined and the pixel invalid.
MIN_UP_NORM = 0.5
_EDGE = 1e-9
#: The transforms' compiled kernels (``pfields[fast]``): ``resample_field``'s.
KERNELS = Kernels("pfields.transforms._compiled_kernels")


@dataclasses.dataclass(frozen=True)
class Resize(Transform):
    """Scale the image to ``width × height`` pixels: ``(x, y) → (sx·x, sy·y)``.

    Parameters
    ----------
    width, height : int
        Output size in pixels; ``sx = width / W``, ``sy = height / H`` (image edges map
        to image edges, so pixel centres map by ``(j + 0.5)·sx``).

    Notes
    -----
    Cameras follow their model's resize rule (models with focal lengths and a principal
    point keep their model: ``fx, cx`` scale by ``sx`` and ``fy, cy`` by ``sy``); others
    compose the scaling as a [`Warped`][pfields.cameras.Warped] camera. Fields are resampled as in
    [`resample_field`][pfields.transforms._warps.resample_field]; with ``J = diag(sx, sy)`` up
    vectors become
    ``normalize(diag(sx, sy)·u)``. Images go through ``cv2.resize``, whose
    source positions ``(j + 0.5)/sx − 0.5`` (OpenCV pixels) are exactly this map;
    pixels near the edge are replicated (``border`` does not apply).
    """

    width: int
    height: int

    def _validate(self) -> None:
        width, height = check_image_size(self.width, self.height)
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)

    def _output_size(self, size: Size | None) -> Size:
        return (self.width, self.height)

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        if size is None:
            return None
        return np.diag([self.width / size[0], self.height / size[1], 1.0])

    def _image(
        self, image: NDArray[Any], interpolation: str, border: str, border_value: Any
    ) -> NDArray[Any]:
        cv2 = cv2_module()
        flag = cv2_interpolation(interpolation, resize=True)
        size = (self.width, self.height)
        return per_channel_chunks(
            image,
            lambda im, _: cv2.resize(im, size, interpolation=flag),
            # Area interpolation that is not an integer downscale takes at most 4.
            max_channels=4 if flag == cv2.INTER_AREA else _RESIZE_CHANNELS,
        )

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        m = self._matrix(self.input_size)
        assert m is not None
        return resample_field(field, m, (self.width, self.height))

    def _camera(self, camera: Camera) -> Camera:
        out = camera._resize(self.width, self.height)
        if out is None:
            sx, sy = self.width / camera.width, self.height / camera.height
            out = camera._warp(np.diag([sx, sy, 1.0]), self.width, self.height)
        return out

    def _inverse(self) -> Transform:
        w, h = require(self.input_size, self, "inverse()")
        return Resize(w, h, input_size=(self.width, self.height))


#: Most channels ``cv2.resize`` takes in one call (its Python binding refuses more than 128;
#: area interpolation, when the scale is not an integer downscale, refuses more than 4).
_RESIZE_CHANNELS = 128


@dataclasses.dataclass(frozen=True)
class Rotate(Transform):
    """Rotate the image content by ``angle`` radians counter-clockwise about ``center``.

    Parameters
    ----------
    angle : float
        Radians; ``> 0`` turns the content counter-clockwise on screen, like
        [`Rot90`][pfields.transforms.Rot90] (``Rotate(π/2)`` about the centre of a square image is
        ``Rot90(1)``).
    center : (float, float), optional
        Pixel coordinates of the fixed point; default the image centre ``(W/2, H/2)``.

    Notes
    -----
    Matrix ``p → c + R(p − c)`` with ``R = [[cos θ, sin θ], [−sin θ, cos θ]]``; the output
    has the input's size. Cameras follow their model's rotation rule: a pinhole camera
    with ``fx == fy`` stays a pinhole with ``roll + θ`` and principal point
    ``c + R(pp − c)``; other cameras become [`Warped`][pfields.cameras.Warped]. The
    camera turns by ``wrap_angle(θ)``, the angle of ``(cos θ, sin θ)``: the rotation the
    matrix, image and field apply, for every finite ``θ``. Fields are
    resampled ([`resample_field`][pfields.transforms._warps.resample_field]) and up vectors rotated
    by ``R``.
    """

    angle: float
    center: tuple[float, float] | None = None

    def _validate(self) -> None:
        object.__setattr__(self, "angle", check_finite("angle", self.angle))
        if self.center is not None:
            x, y = check_pair("center (x, y)", self.center)
            object.__setattr__(
                self, "center", (check_finite("center x", x), check_finite("center y", y))
            )

    def _center(self, size: Size | None) -> tuple[float, float] | None:
        if self.center is not None:
            return self.center
        if size is None:
            return None
        return (size[0] / 2.0, size[1] / 2.0)

    def _output_size(self, size: Size | None) -> Size | None:
        return size

    def _rotation(self) -> NDArray[np.float64]:
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.array([[c, s], [-s, c]])

    def _matrix(self, size: Size | None) -> NDArray[np.float64] | None:
        centre = self._center(size)
        if centre is None:
            return None
        m = np.eye(3)
        m[:2, :2] = self._rotation()
        out: NDArray[np.float64] = translation(*centre) @ m @ translation(-centre[0], -centre[1])
        return out

    def _image(
        self, image: NDArray[Any], interpolation: str, border: str, border_value: Any
    ) -> NDArray[Any]:
        m = self._matrix(self.input_size)
        assert m is not None
        return warp_image(
            image, m, (image.shape[1], image.shape[0]), interpolation, border, border_value
        )

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        m = self._matrix(self.input_size)
        assert m is not None
        return resample_field(field, m, (field.width, field.height))

    def _camera(self, camera: Camera) -> Camera:
        m = self._matrix((camera.width, camera.height))
        assert m is not None
        # The camera turns by the angle the matrix applies: its cosine and sine, wrapped
        # (``wrap_angle``), so that a huge angle cannot round the camera's roll away.
        out = camera._rotate(wrap_angle(self.angle), m)
        if out is None:
            out = camera._warp(m, camera.width, camera.height)
        return out

    def _inverse(self) -> Transform:
        return Rotate(-self.angle, self.center, input_size=self.input_size)


@dataclasses.dataclass(frozen=True, eq=False)
class Homography(Transform):
    """Warp the image by a planar homography into a ``width × height`` output.

    Parameters
    ----------
    matrix : array_like, shape (3, 3)
        Maps input pixel coordinates to output pixel coordinates (pfields convention,
        centres at ``+0.5``) in homogeneous form. Must be finite, with a condition number
        in image units of at most ``HOMOGRAPHY_CONDITION_LIMIT`` (1e8,
        [`pfields.limits`][pfields.limits]). Stored normalised (``.matrix``): scaled so that
        ``|H[2, 2]| = 1`` (or its largest entry is ±1 when ``H[2, 2]`` is nearly 0) and
        signed so that the centre of the output comes from a point in front of the map;
        ``H`` and ``c·H`` are the same transform for every ``c ≠ 0`` (to rounding).
    width, height : int
        Output size in pixels.

    Notes
    -----
    Cameras become ``Warped(camera, matrix, width, height)`` (a Warped camera's
    homography is composed). Fields are resampled by
    [`resample_field`][pfields.transforms._warps.resample_field]: each
    output pixel ``p`` looks up its source ``q = H⁻¹ p``; latitude is interpolated, up
    vectors are interpolated as vectors, pushed through the Jacobian of the map at
    ``q`` and renormalised. Images go through ``cv2.warpPerspective`` with the
    half-pixel shift to OpenCV's integer pixel centres.
    """

    matrix_: NDArray[np.float64]
    width: int
    height: int

    def __init__(
        self,
        matrix: ArrayLike,
        width: int,
        height: int,
        *,
        input_size: Size | None = None,
    ) -> None:
        size = check_image_size(width, height)
        bound = None if input_size is None else check_input_size(input_size)
        object.__setattr__(self, "matrix_", check_homography("matrix", matrix, size, bound))
        object.__setattr__(self, "width", size[0])
        object.__setattr__(self, "height", size[1])
        object.__setattr__(self, "input_size", bound)
        self.__post_init__()

    def _validate(self) -> None:
        self.matrix_.setflags(write=False)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Homography):
            return NotImplemented
        return (self.width, self.height, self.input_size) == (
            other.width,
            other.height,
            other.input_size,
        ) and bool(np.array_equal(self.matrix_, other.matrix_))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (
            f"Homography({self.matrix_.tolist()}, {self.width}, {self.height}, "
            f"input_size={self.input_size})"
        )

    def bind(self, width: int, height: int) -> Transform:
        """Bind to an input image of ``width × height`` pixels."""
        size = check_image_size(width, height)
        if self.input_size is not None and self.input_size != size:
            return super().bind(width, height)
        return Homography(self.matrix_, self.width, self.height, input_size=size)

    def _output_size(self, size: Size | None) -> Size:
        return (self.width, self.height)

    def _matrix(self, size: Size | None) -> NDArray[np.float64]:
        return self.matrix_

    def _image(
        self, image: NDArray[Any], interpolation: str, border: str, border_value: Any
    ) -> NDArray[Any]:
        return warp_image(
            image, self.matrix_, (self.width, self.height), interpolation, border, border_value
        )

    def _field(self, field: PerspectiveField) -> PerspectiveField:
        return resample_field(field, self.matrix_, (self.width, self.height))

    def _camera(self, camera: Camera) -> Camera:
        return camera._warp(self.matrix_, self.width, self.height)

    def _inverse(self) -> Transform:
        w, h = require(self.input_size, self, "inverse()")
        return Homography(np.linalg.inv(self.matrix_), w, h, input_size=(self.width, self.height))


# -- kernels -----------------------------------------------------------------------------


def _is_affine(m: NDArray[np.float64]) -> bool:
    return bool(m[2, 0] == 0 and m[2, 1] == 0)


def warp_image(
    image: NDArray[Any],
    m: NDArray[np.float64],
    size: Size,
    interpolation: str,
    border: str,
    border_value: float | tuple[float, ...],
) -> NDArray[Any]:
    """Warp an image by the pfields-pixel map ``m`` into ``size`` with OpenCV."""
    cv2 = cv2_module()
    inverse = to_opencv(np.linalg.inv(m / m[2, 2] if m[2, 2] != 0 else m))
    flags = cv2_interpolation(interpolation, resize=False) | cv2.WARP_INVERSE_MAP
    mode = cv2_border(border)
    channels = 1 if image.ndim == 2 else image.shape[2]
    values = border_values(border_value, channels)
    if _is_affine(inverse):
        affine = inverse[:2] / inverse[2, 2]

        def run(im: NDArray[Any], first: int) -> Any:
            value = opencv_scalar(values, first)
            return cv2.warpAffine(im, affine, size, flags=flags, borderMode=mode, borderValue=value)
    else:

        def run(im: NDArray[Any], first: int) -> Any:
            value = opencv_scalar(values, first)
            return cv2.warpPerspective(
                im, inverse, size, flags=flags, borderMode=mode, borderValue=value
            )

    return per_channel_chunks(image, run)


def resample_field(
    field: PerspectiveField, matrix: NDArray[np.float64], size: Size
) -> PerspectiveField:
    """Resample a field through a homography by inverse mapping.

    Parameters
    ----------
    field : PerspectiveField
        Source field, shape ``(..., H, W)``.
    matrix : ndarray, shape (3, 3)
        Forward map from source to output pixel coordinates (centres at ``+0.5``).
    size : (int, int)
        Output ``(width, height)``.

    Returns
    -------
    PerspectiveField
        Shape ``(..., height, width)``, the source dtype.

    Raises
    ------
    InvalidInputError
        For a matrix that is not a finite, well-conditioned 3×3 homography (see
        [`Homography`][pfields.transforms.Homography]), or sizes outside ``[1, MAX_SIZE]``.

    Notes
    -----
    The matrix is normalised like [`Homography`][pfields.transforms.Homography]'s. Each output
    pixel ``p`` has its source ``q = H⁻¹ p``. Latitude and the up vectors
    (as 2-vectors) are interpolated bilinearly at ``q`` from the valid source pixels;
    the up vector is then pushed through the Jacobian ``J = ∂p/∂q`` — for a
    homography ``J ∝ H[:2, :2] − p ⊗ H[2, :2]`` with a positive factor — and
    renormalised. A pixel is invalid where a bilinear neighbour of ``q`` is invalid or
    outside the source image (``q`` outside
    ``[0.5, W − 0.5] × [0.5, H − 0.5]``), where ``q`` lies beyond the line at infinity,
    or where the interpolated up vector is shorter than ``MIN_UP_NORM``.

    The interpolation runs in OpenCV on float32 channels, for both float32 and float64
    fields (``cv2.warpPerspective``/``warpAffine``, or ``cv2.resize`` for pure
    scalings); float32 rounding (~1e-7 rad) is far below the interpolation error.
    OpenCV 5 interpolates float32 at exact positions; OpenCV 4 quantises bilinear
    positions to ``RESAMPLING_WEIGHT_STEP`` = 1/32 pixel in its warps. The error on a
    smooth field ``f`` is at most ``(|f_xx| + |f_yy|)/8 + (|f_x| + |f_y|)/64`` (source
    pixels; bilinear remainder plus the quantisation, kept so the bound holds for both
    versions), multiplied for up vectors by the condition number of ``J``;
    [`pfields.testing.assert_equivariant`][pfields.testing.assert_equivariant] uses this bound.
    With ``pfields[fast]`` (numba), outputs of at least ``MIN_PIXELS`` pixels take a
    compiled kernel with exact bilinear weights and the same rules, within that bound of
    this route (``PFIELDS_COMPILED=0`` selects this one).
    """
    check_field(field)
    if len(field.shape) < 2:
        raise InvalidInputError(f"field must have shape (..., H, W); got {field.shape}")
    size = check_image_size(*check_pair("size (width, height)", size))
    h, w = field.shape[-2:]
    m = check_homography("matrix", matrix, size, (w, h))
    lead = field.shape[:-2]
    if not lead:
        up, latitude, valid = _resample_one(field.up, field.latitude, field.valid, m, size)
        return PerspectiveField.unchecked(up, latitude, valid)
    parts = [
        _resample_one(field.up[i], field.latitude[i], field.valid[i], m, size)
        for i in np.ndindex(*lead)
    ]
    out_w, out_h = size
    up = np.stack([p[0] for p in parts]).reshape(*lead, out_h, out_w, 2)
    latitude = np.stack([p[1] for p in parts]).reshape(*lead, out_h, out_w)
    valid = np.stack([p[2] for p in parts]).reshape(*lead, out_h, out_w)
    return PerspectiveField.unchecked(up, latitude, valid)


def _inside(q: NDArray[np.float64], n: int) -> NDArray[np.bool_]:
    """Source positions whose bilinear neighbours lie inside ``[0, n)`` pixel centres."""
    out: NDArray[np.bool_] = (q >= 0.5 - _EDGE) & (q <= n - 0.5 + _EDGE)
    return out


#: Output pixels per band of rows: each band is warped and finished while it is in cache.
_BAND_PIXELS = 1 << 17


def _bands(height: int, width: int) -> list[tuple[int, int]]:
    return list(row_blocks(height, width, _BAND_PIXELS))


def _resample_compiled(
    up: NDArray[Any], latitude: NDArray[Any], m: NDArray[np.float64], size: Size
) -> tuple[NDArray[Any], NDArray[Any], NDArray[np.bool_]] | None:
    """``_resample_one`` by the compiled kernel; None when it did not run.

    The kernel computes the source positions in float64 and interpolates with exact
    bilinear weights in the field's dtype (the NumPy route: OpenCV's float32
    interpolation), and tests the source's edges with the ``_EDGE`` tolerance of the
    resize path (docs/transforms.md, "Resampling fields").
    """
    if up.dtype != latitude.dtype:
        return None
    out_w, out_h = size
    inverse = np.linalg.inv(m)
    constants = np.concatenate(
        [inverse.ravel(), m[:2, :2].ravel(), m[2, :2], [_EDGE, MIN_UP_NORM**2]]
    ).astype(np.float64)
    up_out = np.empty((out_h, out_w, 2), dtype=latitude.dtype)
    lat_out = np.empty((out_h, out_w), dtype=latitude.dtype)
    valid_out = np.empty((out_h, out_w), dtype=bool)
    lat_in, up_in = np.ascontiguousarray(latitude), np.ascontiguousarray(up)
    if not KERNELS.run_rows(
        "resample_field", out_h, lat_in, up_in, constants, up_out, lat_out, valid_out
    ):
        return None
    return up_out, lat_out, valid_out


def _resample_one(
    up: NDArray[Any],
    latitude: NDArray[Any],
    valid: NDArray[np.bool_],
    m: NDArray[np.float64],
    size: Size,
) -> tuple[NDArray[Any], NDArray[Any], NDArray[np.bool_]]:
    """Resample one ``(H, W)`` field; returns up, latitude, valid (contiguous, new).

    Invalid source pixels hold NaN (a PerspectiveField invariant) and the warps fill
    outside the source with NaN, so an output value is NaN exactly where a bilinear
    neighbour is invalid or outside: validity needs no channel of its own.

    Latitude and up are packed into one 3-channel float32 image (OpenCV's 2-channel float
    warp is 2.4× slower than its 3-channel one). Each band of output rows is warped on
    its own (the map restricted to those rows), then turned into the outputs while it is
    in cache: no full-size intermediate.
    """
    h, w = latitude.shape
    out_w, out_h = size
    if not valid.all():
        # Fields built with PerspectiveField already hold NaN there; make sure.
        latitude = np.where(valid, latitude, np.nan)
        up = np.where(valid[..., None], up, np.nan)
    if KERNELS.use(out_w * out_h):
        compiled = _resample_compiled(up, latitude, m, size)
        if compiled is not None:
            return compiled
    cv2 = cv2_module()
    dt = np.dtype(np.float32)
    packed = np.empty((h, w, 3), dtype=dt)
    lat_in = np.ascontiguousarray(latitude)
    up_in = np.ascontiguousarray(up)

    def pack(r0: int, r1: int) -> None:
        cv2.merge([lat_in[r0:r1].astype(dt, copy=False), up_in[r0:r1].astype(dt, copy=False)],
                  dst=packed[r0:r1])  # fmt: skip

    run_bands(pack, _bands(h, w))  # NumPy and OpenCV release the GIL: the cores at once
    inverse: NDArray[np.float64] = np.asarray(np.linalg.inv(m), dtype=np.float64)
    xs = np.arange(out_w, dtype=np.float64) + 0.5
    ys = np.arange(out_h, dtype=np.float64) + 0.5
    affine = _is_affine(m)
    scaling = affine and m[0, 1] == 0 and m[1, 0] == 0 and m[0, 2] == 0 and m[1, 2] == 0
    resize = scaling and math.isclose(m[0, 0] * w, out_w) and math.isclose(m[1, 1] * h, out_h)
    inverse_cv = to_opencv(inverse)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    border = {"borderMode": cv2.BORDER_CONSTANT, "borderValue": (math.nan,) * 4}
    inside: NDArray[np.bool_] | None = None
    whole: NDArray[Any] | None = None
    if resize:
        # cv2.resize samples exactly at (j + 0.5)/sx (not quantised) but replicates its
        # edges, hence the explicit inside test per row and column.
        whole = cv2.resize(packed, (out_w, out_h), interpolation=cv2.INTER_LINEAR)
        inside = _inside(ys * inverse[1, 1], h)[:, None] & _inside(xs * inverse[0, 0], w)[None, :]
    beyond_horizon = False
    if not affine:
        corners = inverse[2, 0] * np.array([0, out_w, 0, out_w]) + inverse[2, 1] * np.array(
            [0, 0, out_h, out_h]
        )
        beyond_horizon = bool(np.any(corners + inverse[2, 2] <= 0))
    j = m[:2, :2]
    isotropic = affine and j[0, 1] == 0 and j[1, 0] == 0 and j[0, 0] == j[1, 1]
    a00 = (m[0, 0] - xs * m[2, 0]).astype(dt)
    a01 = (m[0, 1] - xs * m[2, 1]).astype(dt)
    a10 = (m[1, 0] - ys * m[2, 0]).astype(dt)[:, None]
    a11 = (m[1, 1] - ys * m[2, 1]).astype(dt)[:, None]
    out_dt = latitude.dtype
    up_out = np.empty((out_h, out_w, 2), dtype=out_dt)
    lat_all = np.empty((out_h, out_w), dtype=out_dt)
    ok_all = np.empty((out_h, out_w), dtype=bool)

    def band(r0: int, r1: int) -> None:
        shape = (r1 - r0, out_w)
        if whole is not None:
            warped = whole[r0:r1]
        else:
            # Output row r0 + b is band row b: the inverse map of the band is inverse ∘ T.
            shifted = inverse_cv @ np.array([[1.0, 0.0, 0.0], [0.0, 1.0, r0], [0.0, 0.0, 1.0]])
            if affine:
                warped = cv2.warpAffine(packed, shifted[:2] / shifted[2, 2], shape[::-1],
                                        flags=flags, **border)  # fmt: skip
            else:
                warped = cv2.warpPerspective(packed, shifted, shape[::-1], flags=flags, **border)
        # (n, 3) → (3, n) with cv2.transpose: the fastest way to planar channels.
        planes = cv2.transpose(warped.reshape(-1, 3))
        lat_b, vx, vy = (planes[k].reshape(shape) for k in range(3))
        with np.errstate(all="ignore"):
            # NaN (invalid or outside neighbours) compares False.
            ok = ok_all[r0:r1]
            np.greater(cv2.magnitude(vx, vy), MIN_UP_NORM, out=ok)
            if inside is not None:
                ok &= inside[r0:r1]
            if beyond_horizon:
                # Output pixels whose source lies beyond the line at infinity.
                w_row = inverse[2, 1] * ys[r0:r1] + inverse[2, 2]
                ok &= (inverse[2, 0] * xs[None, :] + w_row[:, None]) > 0
            if not ok.all():
                # A NaN in vx makes the norm, hence both components, NaN below.
                bad = ~ok
                np.copyto(lat_b, np.nan, where=bad)
                np.copyto(vx, np.nan, where=bad)
            if not isotropic:
                ux = vx * a00
                ux += vy * a01
                vx *= a10[r0:r1]
                vy *= a11[r0:r1]
                vy += vx
                vx = ux
            # Normalise in the output dtype (unit vectors to its precision).
            vx = vx.astype(out_dt, copy=False)
            vy = vy.astype(out_dt, copy=False)
            norm = cv2.magnitude(vx, vy)
            vx /= norm
            vy /= norm
        if up_out.dtype == vx.dtype:
            cv2.merge([vx, vy], dst=up_out[r0:r1])
        else:
            up_out[r0:r1] = cv2.merge([vx, vy])
        np.clip(lat_b, -math.pi / 2, math.pi / 2, out=lat_all[r0:r1])

    run_bands(band, _bands(out_h, out_w))
    return up_out, lat_all, ok_all
