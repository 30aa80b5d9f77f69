"""COLMAP camera models (``cameras.txt``, ``pycolmap.Camera``) ↔ pfields cameras.

COLMAP's pixel convention is pfields': the first pixel's centre is ``(0.5, 0.5)``, so a
COLMAP ``cx, cy`` *is* pfields' ``cx, cy`` (no half-pixel shift, unlike OpenCV's ``K``).
Every COLMAP model name converts (parameters in COLMAP's order; the full table, with
pfields' parameter for each of COLMAP's, is in [interop](../interop.md)):

- ``SIMPLE_PINHOLE``, ``PINHOLE`` → [`Pinhole`][pfields.Pinhole];
- ``SIMPLE_RADIAL`` (``k`` = ``k1``), ``RADIAL``, ``OPENCV``, ``FULL_OPENCV`` →
  [`BrownConrady`][pfields.BrownConrady];
- ``SIMPLE_FISHEYE``, ``FISHEYE`` (``k = 0``), ``SIMPLE_RADIAL_FISHEYE`` (``k`` = ``k1``),
  ``RADIAL_FISHEYE``, ``OPENCV_FISHEYE`` → [`KannalaBrandt`][pfields.KannalaBrandt];
- ``THIN_PRISM_FISHEYE`` (``sx1, sy1`` = ``s1, s3``) →
  [`ThinPrismFisheye`][pfields.ThinPrismFisheye];
- ``RAD_TAN_THIN_PRISM_FISHEYE`` (``k0…k5, p0, p1, s0…s3`` = ``k1…k6, p2, p1, s1…s4``) →
  [`RadTanThinPrismFisheye`][pfields.RadTanThinPrismFisheye];
- ``FOV`` → [`FieldOfView`][pfields.FieldOfView]; ``SIMPLE_DIVISION``, ``DIVISION``
  (``k`` = ``k1``) → [`Division`][pfields.Division]; ``EUCM`` →
  [`EnhancedUnified`][pfields.EnhancedUnified];
- ``EQUIRECTANGULAR`` (``w, h``: the whole panorama's size) →
  [`Equirectangular`][pfields.Equirectangular] with ``fx = w/2π``, ``cx = w/2``,
  ``fy = h/π``, ``cy = h/2``.

[`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap] returns the most specific
COLMAP model of the camera's class (fewest parameters) that represents it exactly, so
``camera_to_colmap(camera_from_colmap(m, w, h, p))`` gives back ``m`` and ``p`` — unless
``p`` has zeros that a simpler model of the same class leaves out (``RADIAL`` with
``k2 = 0`` comes back as ``SIMPLE_RADIAL``: the same camera). A
[`UnifiedSpherical`][pfields.UnifiedSpherical] camera converts to ``EUCM`` with
``beta = 1`` (``alpha = ξ/(1 + ξ)``, focal lengths divided by ``1 + ξ``; equal to
rounding). COLMAP cameras carry no orientation: roll and pitch are arguments of
[`camera_from_colmap`][pfields.interop.colmap.camera_from_colmap] and are dropped by
[`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap].

COLMAP images rays in front of the camera only (``z > 0``) and does not mark the pixels
beyond a lens's fold; pfields images every ray its model can and marks the pixels beyond
the fold invalid (see [cameras](../cameras.md)). Where both answer they agree to 1e-9 px
and 1e-10 rad (``tests/interop/test_colmap.py`` against ``pycolmap``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._checks import as_float_array, check_size
from ..cameras import (
    BrownConrady,
    Camera,
    Division,
    EnhancedUnified,
    Equirectangular,
    FieldOfView,
    IntrinsicCamera,
    KannalaBrandt,
    Pinhole,
    RadTanThinPrismFisheye,
    ThinPrismFisheye,
    UnifiedSpherical,
    check_camera,
)
from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "COLMAP_MODELS",
    "COLMAP_MODEL_IDS",
    "ColmapCamera",
    "camera_from_colmap",
    "camera_to_colmap",
]


#: COLMAP's model ids (``pycolmap.CameraModelId``), as ``cameras.bin`` stores them.
COLMAP_MODEL_IDS: dict[str, int] = {
    "SIMPLE_PINHOLE": 0,
    "PINHOLE": 1,
    "SIMPLE_RADIAL": 2,
    "RADIAL": 3,
    "OPENCV": 4,
    "OPENCV_FISHEYE": 5,
    "FULL_OPENCV": 6,
    "FOV": 7,
    "SIMPLE_RADIAL_FISHEYE": 8,
    "RADIAL_FISHEYE": 9,
    "THIN_PRISM_FISHEYE": 10,
    "RAD_TAN_THIN_PRISM_FISHEYE": 11,
    "SIMPLE_DIVISION": 12,
    "DIVISION": 13,
    "SIMPLE_FISHEYE": 14,
    "FISHEYE": 15,
    "EUCM": 16,
    "EQUIRECTANGULAR": 17,
}


class ColmapCamera(NamedTuple):
    """A COLMAP camera: what ``cameras.txt`` holds on one line (without the id).

    Attributes
    ----------
    model : str
        COLMAP's model name (``"OPENCV"``, ...).
    width, height : int
        Image size in pixels.
    params : tuple of float
        COLMAP's parameters in COLMAP's order (``pycolmap.Camera.params_info``), pixels.
    """

    model: str
    width: int
    height: int
    params: tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class _Model:
    """One COLMAP model: its parameter names and where each goes in a pfields camera."""

    name: str
    camera: type[IntrinsicCamera]
    colmap_params: tuple[str, ...]  # COLMAP's names, COLMAP's order (params_info)
    pfields_params: tuple[str, ...]  # the pfields field of each (``f`` sets fx and fy)


_FOCAL = ("f", "cx", "cy")
_FOCALS = ("fx", "fy", "cx", "cy")

# Most specific first within each pfields class (fewest parameters).
_TABLE = (
    _Model("SIMPLE_PINHOLE", Pinhole, _FOCAL, _FOCAL),
    _Model("PINHOLE", Pinhole, _FOCALS, _FOCALS),
    _Model("SIMPLE_RADIAL", BrownConrady, (*_FOCAL, "k"), (*_FOCAL, "k1")),
    _Model("RADIAL", BrownConrady, (*_FOCAL, "k1", "k2"), (*_FOCAL, "k1", "k2")),
    _Model(
        "OPENCV",
        BrownConrady,
        (*_FOCALS, "k1", "k2", "p1", "p2"),
        (*_FOCALS, "k1", "k2", "p1", "p2"),
    ),
    _Model(
        "FULL_OPENCV",
        BrownConrady,
        (*_FOCALS, "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
        (*_FOCALS, "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    ),
    _Model("SIMPLE_FISHEYE", KannalaBrandt, _FOCAL, _FOCAL),
    _Model("FISHEYE", KannalaBrandt, _FOCALS, _FOCALS),
    _Model("SIMPLE_RADIAL_FISHEYE", KannalaBrandt, (*_FOCAL, "k"), (*_FOCAL, "k1")),
    _Model("RADIAL_FISHEYE", KannalaBrandt, (*_FOCAL, "k1", "k2"), (*_FOCAL, "k1", "k2")),
    _Model(
        "OPENCV_FISHEYE",
        KannalaBrandt,
        (*_FOCALS, "k1", "k2", "k3", "k4"),
        (*_FOCALS, "k1", "k2", "k3", "k4"),
    ),
    _Model(
        "THIN_PRISM_FISHEYE",
        ThinPrismFisheye,
        (*_FOCALS, "k1", "k2", "p1", "p2", "k3", "k4", "sx1", "sy1"),
        (*_FOCALS, "k1", "k2", "p1", "p2", "k3", "k4", "s1", "s3"),
    ),
    _Model(
        "RAD_TAN_THIN_PRISM_FISHEYE",
        RadTanThinPrismFisheye,
        (*_FOCALS, "k0", "k1", "k2", "k3", "k4", "k5", "p0", "p1", "s0", "s1", "s2", "s3"),
        (*_FOCALS, "k1", "k2", "k3", "k4", "k5", "k6", "p2", "p1", "s1", "s2", "s3", "s4"),
    ),
    _Model("FOV", FieldOfView, (*_FOCALS, "omega"), (*_FOCALS, "omega")),
    _Model("SIMPLE_DIVISION", Division, (*_FOCAL, "k"), (*_FOCAL, "k1")),
    _Model("DIVISION", Division, (*_FOCALS, "k"), (*_FOCALS, "k1")),
    _Model("EUCM", EnhancedUnified, (*_FOCALS, "alpha", "beta"), (*_FOCALS, "alpha", "beta")),
    _Model("EQUIRECTANGULAR", Equirectangular, ("w", "h"), ("w", "h")),
)
_BY_NAME = {m.name: m for m in _TABLE}

#: Every COLMAP model name ``camera_from_colmap`` converts, with its parameter names.
COLMAP_MODELS: dict[str, tuple[str, ...]] = {m.name: m.colmap_params for m in _TABLE}

#: Relative tolerance of an equirectangular camera's centre to its focal (``cx = π fx``).
_EQUIRECTANGULAR_TOLERANCE = 1e-12


def camera_from_colmap(
    model: Any,
    width: int | None = None,
    height: int | None = None,
    params: ArrayLike | None = None,
    *,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> IntrinsicCamera:
    """The pfields camera of a COLMAP camera.

    Parameters
    ----------
    model : str or pycolmap.Camera
        A COLMAP model name (a key of ``COLMAP_MODELS``,
        as in ``cameras.txt``), or a ``pycolmap.Camera`` (then ``width``, ``height`` and
        ``params`` come from it and must not be given).
    width, height : int
        Image size in pixels.
    params : array_like, shape (n,) or (B, n)
        COLMAP's parameters in COLMAP's order (``pycolmap.Camera.params_info``), pixels
        with COLMAP's (and pfields') pixel centres at ``+0.5``; ``B`` rows give a batch of
        ``B`` cameras of one model and one image size.
    roll, pitch : float or array_like of shape (B,), optional
        Orientation to gravity in radians (a COLMAP camera has none; it is the image's).

    Returns
    -------
    IntrinsicCamera
        The camera of the table in [`pfields.interop.colmap`][pfields.interop.colmap]; for
        ``(B, n)`` parameters a batch (``batch_shape == (B,)``, NumPy float64 parameters,
        ``batch[i]`` the camera of row ``i``).

    Raises
    ------
    InvalidInputError
        For an unknown model name, a wrong number of parameters, non-finite parameters,
        or parameters outside the pfields model's domain (the error names the parameter).
    InvalidTypeError
        For a ``model`` that is neither a string nor a ``pycolmap.Camera``.

    Examples
    --------
    >>> from pfields.interop import colmap
    >>> cam = colmap.camera_from_colmap("SIMPLE_RADIAL", 640, 480, [500, 320, 240, -0.1])
    >>> type(cam).__name__, cam.fx, cam.fy, cam.cx, cam.k1
    ('BrownConrady', 500.0, 500.0, 320.0, -0.1)
    >>> colmap.camera_to_colmap(cam)
    ColmapCamera(model='SIMPLE_RADIAL', width=640, height=480, params=(500.0, 320.0, 240.0, -0.1))
    """
    if not isinstance(model, str):
        model, width, height, params = _from_pycolmap(model, width, height, params)
    spec = _BY_NAME.get(model)
    if spec is None:
        raise InvalidInputError(
            f"model must be a COLMAP camera model name ({', '.join(_BY_NAME)}); got {model!r}"
        )
    if width is None or height is None or params is None:
        raise InvalidInputError(f"{model} needs width, height and params")
    w = check_size("width", width)
    h = check_size("height", height)
    p = np.asarray(as_float_array("params", params), dtype=np.float64)
    n = len(spec.colmap_params)
    if p.ndim not in (1, 2) or p.shape[-1] != n or p.size == 0:
        raise InvalidInputError(
            f"params of {model} must be ({', '.join(spec.colmap_params)}): {n} values, or "
            f"B rows of them (shape (B, {n})); got shape {p.shape}"
        )
    if not np.isfinite(p).all():
        bad = np.argwhere(~np.isfinite(p))[0]
        raise InvalidInputError(
            f"params must be finite; got {p[tuple(bad)]} at params[{', '.join(map(str, bad))}]"
        )
    # a number per parameter for one camera, a (B,) column for a batch
    columns: list[Any] = [float(v) for v in p] if p.ndim == 1 else list(p.T.copy())
    values = dict(zip(spec.pfields_params, columns, strict=True))
    if spec.camera is Equirectangular:
        pw, ph = values.pop("w"), values.pop("h")
        if not (np.all(pw > 0) and np.all(ph > 0)):
            raise InvalidInputError(
                f"params of EQUIRECTANGULAR (w, h) must be positive; got {pw}, {ph}"
            )
        values = {"fx": pw / (2 * math.pi), "fy": ph / math.pi, "cx": pw / 2, "cy": ph / 2}
    elif "f" in values:
        values["fx"] = values.pop("f")
        values["fy"] = values["fx"] if p.ndim == 1 else values["fx"].copy()
    factory: Any = spec.camera
    camera: IntrinsicCamera = factory(w, h, roll=roll, pitch=pitch, **values)
    return camera


def camera_to_colmap(camera: Camera, *, model: str | None = None) -> ColmapCamera:
    """The most specific COLMAP camera that represents a pfields camera exactly.

    Parameters
    ----------
    camera : Camera
        A camera of a class in the table of [`pfields.interop.colmap`][pfields.interop.colmap]
        (or a [`UnifiedSpherical`][pfields.UnifiedSpherical], which becomes ``EUCM``); one
        camera (a batch converts item by item: ``[camera_to_colmap(c) for c in batch]``).
    model : str, optional
        The COLMAP model to write it as (``"OPENCV"`` for an ``OPENCV`` camera whose
        ``p1 = p2 = 0``, which would otherwise come back as ``RADIAL``); default: the most
        specific that represents it. It must be a model of the camera's class.

    Returns
    -------
    ColmapCamera
        ``(model, width, height, params)``; roll and pitch are not part of a COLMAP
        camera. ``pycolmap.Camera(model=c.model, width=c.width, height=c.height,
        params=c.params)`` builds it in pycolmap.

    Raises
    ------
    InvalidInputError
        For a camera of a COLMAP-representable class with parameters COLMAP has no place
        for (a Brown–Conrady camera with thin-prism terms, an equirectangular crop, ...,
        or parameters ``model`` has no place for): the message names them; for a batch,
        and for a ``model`` that is not a COLMAP model of the camera's class.
    InvalidTypeError
        For a camera of a model COLMAP does not have (a double sphere, a
        [`Warped`][pfields.Warped] camera), or anything that is not a pfields camera.
    """
    cam = check_camera(camera)
    if cam.batch_shape:
        raise InvalidInputError(
            f"camera: a batch of {len(cam)} {cam.model} cameras; a ColmapCamera is one "
            "camera: convert each ([camera_to_colmap(c) for c in batch]) or write the batch "
            "with pfields.interop.colmap_files.write_cameras"
        )
    if isinstance(cam, UnifiedSpherical):
        scale = 1.0 / (1.0 + cam.xi)
        cam = EnhancedUnified(
            cam.width,
            cam.height,
            cam.fx * scale,
            cam.fy * scale,
            cam.cx,
            cam.cy,
            alpha=cam.xi * scale,
            beta=1.0,
        )
    specs = [m for m in _TABLE if m.camera is type(cam)]
    if not specs:
        raise InvalidTypeError(
            f"camera: COLMAP has no model of a {type(cam).__name__} camera; it represents "
            + ", ".join(sorted({m.camera.__name__ for m in _TABLE} | {"UnifiedSpherical"}))
        )
    if model is not None:
        if not isinstance(model, str) or model not in {m.name for m in specs}:
            raise InvalidInputError(
                f"model must be a COLMAP model of a {type(cam).__name__} camera "
                f"({', '.join(m.name for m in specs)}); got {model!r}"
            )
        specs = [_BY_NAME[model]]
    assert isinstance(cam, IntrinsicCamera)
    if isinstance(cam, Equirectangular):
        return _equirectangular_to_colmap(cam)
    own = {p.name: (getattr(cam, p.name), p.default) for p in type(cam).parameters}
    for spec in specs:
        if "f" in spec.pfields_params and cam.fx != cam.fy:
            continue
        if any(
            value != default
            for name, (value, default) in own.items()
            if name not in spec.pfields_params
        ):
            continue
        values = {
            "f": cam.fx,
            **{n: float(getattr(cam, n)) for n in spec.pfields_params if n != "f"},
        }
        return ColmapCamera(
            spec.name, cam.width, cam.height, tuple(values[n] for n in spec.pfields_params)
        )
    widest = specs[-1]
    extra = [
        f"{name} = {value:g}"
        for name, (value, default) in own.items()
        if name not in widest.pfields_params and value != default
    ]
    if "f" in widest.pfields_params and cam.fx != cam.fy:
        extra.insert(0, f"fx = {cam.fx:g} ≠ fy = {cam.fy:g}")
    which = f"{model} has" if model is not None else f"the widest, {widest.name}, has"
    raise InvalidInputError(
        f"camera: {model or 'no COLMAP model'} {'cannot represent' if model else 'represents'}"
        f" this {type(cam).__name__} camera: {', '.join(extra)} ({which} "
        f"{', '.join(widest.colmap_params)})"
    )


def _equirectangular_to_colmap(cam: Equirectangular) -> ColmapCamera:
    """COLMAP's ``EQUIRECTANGULAR`` (a whole panorama of ``2cx × 2cy`` pixels), if it is one."""
    pw, ph = 2.0 * cam.cx, 2.0 * cam.cy
    tol = _EQUIRECTANGULAR_TOLERANCE
    if not (
        pw > 0
        and ph > 0
        and abs(2 * math.pi * cam.fx - pw) <= tol * pw
        and abs(math.pi * cam.fy - ph) <= tol * ph
    ):
        raise InvalidInputError(
            "camera: COLMAP's EQUIRECTANGULAR is a panorama (or its crop) with "
            "fx = w/2π, cx = w/2, fy = h/π, cy = h/2; this camera has "
            f"fx = {cam.fx:g}, cx = {cam.cx:g} (2π fx = {2 * math.pi * cam.fx:g}), "
            f"fy = {cam.fy:g}, cy = {cam.cy:g} (π fy = {math.pi * cam.fy:g})"
        )
    return ColmapCamera("EQUIRECTANGULAR", cam.width, cam.height, (pw, ph))


def _from_pycolmap(
    camera: Any, width: Any, height: Any, params: Any
) -> tuple[str, int, int, ArrayLike]:
    """Model name, size and parameters of a ``pycolmap.Camera`` (duck-typed)."""
    if not all(hasattr(camera, a) for a in ("model_name", "width", "height", "params")):
        raise InvalidTypeError(
            "model must be a COLMAP model name (str) or a pycolmap.Camera; got "
            f"{type(camera).__name__}"
        )
    if width is not None or height is not None or params is not None:
        raise InvalidInputError(
            "width, height and params come from the pycolmap.Camera; do not pass them too"
        )
    return str(camera.model_name), int(camera.width), int(camera.height), camera.params
