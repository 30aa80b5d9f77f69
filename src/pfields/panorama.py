"""Views of equirectangular panoramas, a procedural panorama, and camera samplers.

Rendering is how the paper's training data is made: a camera with known roll, pitch and
intrinsics looks into a 360° × 180° panorama; the view and ``perspective_field(camera)``
form an exact (image, field) pair.

Geometry (DESIGN.md §1, :mod:`pfields.cameras.rotation`): world x right, y down (along
gravity), z forward. ``R = camera_from_world(roll, pitch, yaw)`` takes world directions
to camera directions, so a view pixel with unit camera ray ``r`` looks along the world
direction ``d = Rᵀ r``, whose panorama longitude is ``atan2(dx, dz)`` and latitude
``asin(−dy)``. The panorama is :meth:`pfields.Equirectangular.panorama` ``(W, H)``:
column 0 starts at longitude −π, row 0 at the zenith, so ``d`` lands at
``x = W/2 + W·lon/2π``, ``y = H/2 − H·lat/π`` (pixel centres at ``+0.5``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from ._checks import check_finite, check_size
from .cameras import Camera, Equirectangular, Pinhole, UnifiedSpherical, camera_from_world
from .conventions import OPENCV_OFFSET
from .errors import InvalidInputError, InvalidTypeError

__all__ = [
    "PRESETS",
    "RenderMaps",
    "View",
    "render",
    "render_maps",
    "sample_cameras",
    "synthetic_panorama",
]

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
_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32), np.dtype(np.float64))
_INTERPOLATIONS = ("nearest", "linear", "cubic")


class View(NamedTuple):
    """What a camera sees of a panorama.

    Attributes
    ----------
    image : ndarray, shape (h, w) or (h, w, C)
        The view, same dtype and channel layout as the panorama.
    valid : ndarray of bool, shape (h, w)
        Pixels the camera can see (its model unprojects them). Other pixels hold the
        fill value (NaN for float images, 0 for integers, by default).
    """

    image: NDArray[Any]
    valid: BoolArray


@dataclasses.dataclass(frozen=True, eq=False)
class RenderMaps:
    """Reusable lookup tables from view pixels to panorama pixels.

    Build with :func:`render_maps`; apply to any panorama of ``panorama_shape`` with
    :meth:`apply`. Building the tables is most of the cost of a new view; applying them is
    one ``cv2.remap``.

    Attributes
    ----------
    map_x, map_y : ndarray of float32, shape (h, w)
        Panorama pixel coordinates (pfields convention, centres at ``+0.5``) that each
        view pixel samples: ``map_x`` in ``[0, W]`` (longitude −π to π), ``map_y`` in
        ``[0, H]`` (zenith to nadir). NaN where ``valid`` is False.
    valid : ndarray of bool, shape (h, w)
        View pixels the camera can unproject.
    panorama_shape : (int, int)
        ``(H, W)`` of the panoramas the tables are for.
    camera : Camera
        The view's camera.
    yaw : float
        Longitude of the optical axis, radians.
    """

    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    valid: BoolArray
    panorama_shape: tuple[int, int]
    camera: Camera
    yaw: float
    _cv_x: NDArray[np.float32] = dataclasses.field(repr=False)
    _cv_y: NDArray[np.float32] = dataclasses.field(repr=False)
    _polar_index: NDArray[np.intp] = dataclasses.field(repr=False)
    _polar_x: NDArray[np.float32] = dataclasses.field(repr=False)
    _polar_y: NDArray[np.float32] = dataclasses.field(repr=False)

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
            float64, any number of channels.
        interpolation : {"nearest", "linear", "cubic"}, optional
            Resampling kernel (OpenCV's; cubic is Keys' with ``a = −0.75``).
        fill : float, optional
            Value of pixels the camera cannot see; default NaN for float panoramas and 0
            for integer ones.

        Returns
        -------
        View
            ``(image (h, w[, C]), valid (h, w))``.
        """
        pano = _check_panorama(panorama)
        if pano.shape[:2] != self.panorama_shape:
            raise InvalidInputError(
                f"panorama must have shape {self.panorama_shape} (+ channels) for these maps; "
                f"got {pano.shape}"
            )
        flag = _interpolation_flag(interpolation)
        fill_value = _fill_value(fill, pano.dtype)
        return View(self._remap(pano, flag, fill_value), self.valid)

    def _remap(self, pano: NDArray[Any], flag: int, fill_value: float) -> NDArray[Any]:
        image = np.ascontiguousarray(_remap_channels(pano, self._cv_x, self._cv_y, flag))
        count = self._polar_index.size
        if count:
            # Samples within 1.5 rows of a pole come from two small strips: the rows
            # next to the pole plus the rows reflected across it (see _pole_strips).
            polar = _remap_channels(_pole_strips(pano), self._polar_x, self._polar_y, flag)
            flat = image.reshape(image.shape[0] * image.shape[1], -1)
            flat[self._polar_index] = polar.reshape(-1, flat.shape[1])[:count]
        if not self.valid.all():
            image[~self.valid] = fill_value
        return image


def render_maps(camera: Camera, panorama_shape: Sequence[int], *, yaw: float = 0.0) -> RenderMaps:
    """Lookup tables for rendering ``camera``'s view of panoramas of one size.

    Parameters
    ----------
    camera : Camera
        Any pfields camera (pinhole, unified, equirectangular, warped); its roll and pitch
        orient the view.
    panorama_shape : (int, int)
        ``(H, W)`` of the panoramas (``pano.shape[:2]``).
    yaw : float, optional
        Longitude of the optical axis in radians; ``> 0`` turns right (toward world +x).

    Returns
    -------
    RenderMaps
        Reusable with :meth:`RenderMaps.apply`.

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
    cam = _check_camera(camera)
    shape = _check_shape(panorama_shape)
    yaw_value = check_finite("yaw", yaw)
    height, width = shape
    rotation = camera_from_world(cam.roll, cam.pitch, yaw_value)
    h, w = cam.height, cam.width
    map_x = np.empty((h, w), dtype=np.float32)
    map_y = np.empty((h, w), dtype=np.float32)
    valid = np.ones((h, w), dtype=bool)
    rows = max(1, _BLOCK // w)
    for i0 in range(0, h, rows):  # blocks of rows bound the float64 temporaries
        i1 = min(h, i0 + rows)
        dx, dy, dz, ok = _world_directions(cam, rotation, i0, i1)
        # float64 throughout; the stores into float32 are the only roundings.
        x = np.arctan2(dx, dz)
        x *= width / (2.0 * math.pi)
        x += width / 2.0
        y = np.arctan2(-dy, np.sqrt(dx * dx + dz * dz))
        y *= -height / math.pi
        y += height / 2.0
        map_x[i0:i1] = x
        map_y[i0:i1] = y
        if ok is not None:
            valid[i0:i1] = ok
    # OpenCV addresses pixel centres at integers.
    cv_x = map_x - np.float32(OPENCV_OFFSET)
    cv_y = map_y - np.float32(OPENCV_OFFSET)
    if not valid.all():
        invalid = ~valid
        map_x[invalid] = np.nan
        map_y[invalid] = np.nan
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
    return RenderMaps(
        map_x=_readonly(map_x),
        map_y=_readonly(map_y),
        valid=_readonly(valid),
        panorama_shape=shape,
        camera=cam,
        yaw=yaw_value,
        _cv_x=_readonly(cv_x),
        _cv_y=_readonly(cv_y),
        _polar_index=_readonly(polar_index),
        _polar_x=_readonly(polar_x),
        _polar_y=_readonly(polar_y),
    )


def _world_directions(
    cam: Camera, rotation: NDArray[np.float64], i0: int, i1: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], BoolArray | None]:
    """World directions (not normalised) of the pixel centres of rows ``i0:i1``, and validity.

    ``d = Rᵀ r``. A pinhole ray is ``(xn, yn, 1)`` up to scale, so ``d`` is a sum of a
    per-column and a per-row term (one broadcast add per component, no unit rays needed:
    longitude and latitude do not depend on the length). Other models unproject.
    ``valid`` is None when every pixel is valid.
    """
    if type(cam) is Pinhole:
        xn = ((np.arange(cam.width) + 0.5) - cam.cx) / cam.fx
        yn = ((np.arange(i0, i1) + 0.5) - cam.cy) / cam.fy
        # d_k = R[0, k]·xn + R[1, k]·yn + R[2, k]
        comps = tuple(
            np.add.outer(rotation[1, k] * yn + rotation[2, k], rotation[0, k] * xn)
            for k in range(3)
        )
        return comps[0], comps[1], comps[2], None
    shape = (i1 - i0, cam.width)
    x = np.broadcast_to(np.arange(cam.width) + 0.5, shape)
    y = np.broadcast_to((np.arange(i0, i1) + 0.5)[:, None], shape)
    with np.errstate(all="ignore"):
        rx, ry, rz, valid = cam._unproject_c(x, y)
    valid = valid & np.isfinite(rx) & np.isfinite(ry) & np.isfinite(rz)
    if not valid.all():
        invalid = ~valid
        rx, ry, rz = (np.where(invalid, 0.0, c) for c in (rx, ry, rz))
    # d_k = Σ_j R[j, k] r_j (d = Rᵀ r)
    d = tuple(rotation[0, k] * rx + rotation[1, k] * ry + rotation[2, k] * rz for k in range(3))
    return d[0], d[1], d[2], valid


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
        360° × 180° equirectangular image (:meth:`pfields.Equirectangular.panorama`:
        column 0 at longitude −π, row 0 at the zenith); uint8, uint16, float32 or
        float64, any number of channels. Usually ``W = 2H``; ``H ≥ 4``.
    camera : Camera
        Any pfields camera model, including :class:`pfields.Warped`; the view has its
        size, roll and pitch.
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
        Named tuple ``(image, valid)``: ``image`` has shape ``(h, w)`` or ``(h, w, C)``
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
    See :func:`render_maps` for the maps and their precision; to render many panoramas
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


# -- validation and helpers -------------------------------------------------------------


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _check_camera(camera: object) -> Camera:
    if not isinstance(camera, Camera):
        raise InvalidTypeError(f"camera must be a pfields camera; got {type(camera).__name__}")
    return camera


def _check_shape(shape: Sequence[int]) -> tuple[int, int]:
    try:
        values = tuple(shape)
    except TypeError as error:
        raise InvalidTypeError(
            f"panorama_shape must be (H, W); got {type(shape).__name__}"
        ) from error
    if len(values) != 2:
        raise InvalidInputError(
            f"panorama_shape must be (H, W) — pass pano.shape[:2]; got {values!r}"
        )
    h = check_size("panorama height", values[0])
    w = check_size("panorama width", values[1])
    if w < 2 or h < _MIN_HEIGHT or max(h, w) > _MAX_SIDE:
        raise InvalidInputError(
            f"panorama height must lie in [{_MIN_HEIGHT}, {_MAX_SIDE}] and width in "
            f"[2, {_MAX_SIDE}] pixels (OpenCV remap); got (H, W) = {(h, w)}"
        )
    return h, w


def _check_panorama(panorama: object) -> NDArray[Any]:
    if not isinstance(panorama, np.ndarray):
        raise InvalidTypeError(
            f"panorama must be a numpy array (H, W[, C]); got {type(panorama).__name__}"
        )
    if panorama.dtype not in _DTYPES:
        raise InvalidTypeError(
            f"panorama must be uint8, uint16, float32 or float64; got {panorama.dtype}"
        )
    if panorama.ndim not in (2, 3) or (panorama.ndim == 3 and panorama.shape[2] == 0):
        raise InvalidInputError(
            f"panorama must have shape (H, W) or (H, W, C); got {panorama.shape}"
        )
    _check_shape(panorama.shape[:2])
    return panorama


def _interpolation_flag(interpolation: object) -> int:
    import cv2

    flags = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC}
    if interpolation not in flags:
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
    src: NDArray[Any], map_x: NDArray[np.float32], map_y: NDArray[np.float32], flag: int
) -> NDArray[Any]:
    """``cv2.remap`` with longitude wrap, any channel count (groups of at most four)."""
    import cv2

    if map_x.size == 0:
        return np.empty(map_x.shape + src.shape[2:], dtype=src.dtype)

    def one(channels: NDArray[Any]) -> NDArray[Any]:
        out: NDArray[Any] = cv2.remap(channels, map_x, map_y, flag, borderMode=cv2.BORDER_WRAP)
        return out if out.ndim == channels.ndim else out[..., None]

    if src.ndim == 2 or src.shape[2] <= 4:
        return one(src)
    parts = [one(np.ascontiguousarray(src[..., k : k + 4])) for k in range(0, src.shape[2], 4)]
    return np.concatenate(parts, axis=2)


# -- camera samplers --------------------------------------------------------------------

_DEG = math.pi / 180.0

#: Camera distributions of the paper (radians): the training set and two test sets.
PRESETS: dict[str, dict[str, tuple[float, float]]] = {
    "training": {
        "roll_range": (-45 * _DEG, 45 * _DEG),
        "pitch_range": (-90 * _DEG, 90 * _DEG),
        "vfov_range": (30 * _DEG, 120 * _DEG),
    },
    "stanford2d3d": {
        "roll_range": (-45 * _DEG, 45 * _DEG),
        "pitch_range": (-50 * _DEG, 50 * _DEG),
        "vfov_range": (30 * _DEG, 120 * _DEG),
    },
    "tartanair": {
        "roll_range": (-20 * _DEG, 20 * _DEG),
        "pitch_range": (-45 * _DEG, 30 * _DEG),
        "vfov_range": (74 * _DEG, 74 * _DEG),
    },
}
_MODELS = ("pinhole", "unified", "equirectangular")


def _check_range(
    name: str, value: Sequence[float], low: float, high: float, *, open_low: bool = False
) -> tuple[float, float]:
    try:
        a, b = (check_finite(name, v) for v in value)
    except (TypeError, ValueError) as error:
        if isinstance(error, InvalidInputError | InvalidTypeError):
            raise
        raise InvalidInputError(f"{name} must be a (low, high) pair; got {value!r}") from error
    bad_low = a <= low if open_low else a < low
    if not (a <= b) or bad_low or b > high:
        bracket = "(" if open_low else "["
        raise InvalidInputError(
            f"{name} must be (low, high) with low ≤ high inside {bracket}{low:.6g}, {high:.6g}] "
            f"radians; got ({a:g}, {b:g})"
        )
    return a, b


def sample_cameras(
    n: int,
    rng: np.random.Generator | int | None = None,
    *,
    model: str = "pinhole",
    preset: str | None = None,
    width: int = 320,
    height: int = 320,
    roll_range: Sequence[float] | None = None,
    pitch_range: Sequence[float] | None = None,
    vfov_range: Sequence[float] | None = None,
    principal_point_range: Sequence[float] = (0.0, 0.0),
    xi_range: Sequence[float] = (0.0, 1.0),
) -> list[Camera]:
    """Draw cameras from the paper's distributions (or your own), uniform in each parameter.

    Parameters
    ----------
    n : int
        Number of cameras, ``≥ 0``.
    rng : numpy.random.Generator or int, optional
        Random source (an int seeds ``numpy.random.default_rng``).
    model : {"pinhole", "unified", "equirectangular"}, optional
        Camera model. ``"unified"`` draws ``ξ`` from ``xi_range``; ``"equirectangular"``
        makes square-pixel crops spanning ``vfov`` vertically (``f = H / vfov``).
    preset : {"training", "stanford2d3d", "tartanair"}, optional
        The paper's distributions (:data:`PRESETS`); default ``"training"``: roll
        U[−45°, 45°], pitch U[−90°, 90°], vfov U[30°, 120°]. ``"stanford2d3d"``: roll
        U[−45°, 45°], pitch U[−50°, 50°], vfov U[30°, 120°]. ``"tartanair"``: roll
        U[−20°, 20°], pitch U[−45°, 30°], vfov 74°. Explicit ranges override the preset.
    width, height : int, optional
        Image size in pixels.
    roll_range, pitch_range, vfov_range : (float, float), optional
        Uniform ranges in radians (``low == high`` fixes the value). Pitch must lie in
        ``[−π/2, π/2]`` and vfov in ``(0, π)``.
    principal_point_range : (float, float), optional
        Offset of the principal point from the image centre as a fraction of the size,
        drawn independently for x and y; default centred.
    xi_range : (float, float), optional
        Range of the unified model's ``ξ ≥ 0``.

    Returns
    -------
    list of Camera
        ``n`` cameras; draws are made in blocks per parameter, so for a given generator
        state the result depends only on the arguments.

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> cams = pf.sample_cameras(3, np.random.default_rng(0), preset="tartanair")
    >>> [round(c.vfov, 6) for c in cams] == [round(np.radians(74), 6)] * 3
    True
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise InvalidInputError(f"n must be a whole number ≥ 0; got {n!r}")
    generator = _check_rng(rng)
    if model not in _MODELS:
        raise InvalidInputError(f"model must be one of {_MODELS}; got {model!r}")
    name = "training" if preset is None else preset
    if name not in PRESETS:
        raise InvalidInputError(f"preset must be one of {tuple(PRESETS)}; got {preset!r}")
    base = PRESETS[name]
    w = check_size("width", width)
    h = check_size("height", height)
    half = math.pi / 2
    roll = _check_range("roll_range", roll_range or base["roll_range"], -2 * math.pi, 2 * math.pi)
    pitch = _check_range("pitch_range", pitch_range or base["pitch_range"], -half, half)
    vfov = _check_range("vfov_range", vfov_range or base["vfov_range"], 0.0, math.pi, open_low=True)
    if vfov[1] >= math.pi:
        raise InvalidInputError(f"vfov_range must lie inside (0, π) radians; got {vfov}")
    pp = _check_range("principal_point_range", principal_point_range, -10.0, 10.0)
    xi = _check_range("xi_range", xi_range, 0.0, math.inf)
    count = int(n)
    rolls = generator.uniform(roll[0], roll[1], count)
    pitches = generator.uniform(pitch[0], pitch[1], count)
    vfovs = generator.uniform(vfov[0], vfov[1], count)
    dxs = generator.uniform(pp[0], pp[1], count)
    dys = generator.uniform(pp[0], pp[1], count)
    xis = generator.uniform(xi[0], xi[1], count) if model == "unified" else np.zeros(count)
    out: list[Camera] = []
    for k in range(count):
        r, p, v = float(rolls[k]), float(pitches[k]), float(vfovs[k])
        cx, cy = w / 2 + float(dxs[k]) * w, h / 2 + float(dys[k]) * h
        if model == "pinhole":
            out.append(Pinhole.from_fov(w, h, v, roll=r, pitch=p, cx=cx, cy=cy))
        elif model == "unified":
            out.append(
                UnifiedSpherical.from_fov(w, h, v, float(xis[k]), roll=r, pitch=p, cx=cx, cy=cy)
            )
        else:
            f = h / v
            out.append(Equirectangular(w, h, f, f, cx, cy, roll=r, pitch=p))
    return out


def _check_rng(rng: object) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)):
        return np.random.default_rng(rng)
    raise InvalidTypeError(
        f"rng must be a numpy Generator or an int seed; got {type(rng).__name__}"
    )


# -- the procedural panorama ------------------------------------------------------------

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
        RGB, :meth:`pfields.Equirectangular.panorama` layout.

    Notes
    -----
    The eye is :data:`EYE_HEIGHT` metres above a checkered ground plane (1 m squares, a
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
    w = check_size("width", width)
    h = check_size("height", height)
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
