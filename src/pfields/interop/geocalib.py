"""GeoCalib (``cvg/GeoCalib``) camera vectors and gravity ↔ pfields.

Conventions of GeoCalib (read from ``geocalib/camera.py`` and ``geocalib/gravity.py``):

- a camera is the vector ``[w, h, fx, fy, cx, cy, k1, k2]`` in pixels (GeoCalib pads a
  6- or 7-vector with zeros); its pixel grid is ``arange(0, w)``, i.e. **integer pixel
  centres**, so ``cx_pfields = cx + 0.5``;
- the vector does not say which model it is; GeoCalib's ``camera_models`` name them:

  - ``pinhole``: no distortion (``k1, k2`` unused) → [`Pinhole`][pfields.Pinhole];
  - ``simple_radial``: a normalised point ``p`` (``r = |p|``) is distorted to
    ``p (1 + k1 r²)`` (``k2`` unused) → [`BrownConrady`][pfields.BrownConrady] with ``k1``;
  - ``radial``: ``p (1 + k1 r² + k2 r⁴)`` → [`BrownConrady`][pfields.BrownConrady] with
    ``k1, k2``;
  - ``simple_divisional``: a distorted point ``p`` is undistorted to ``p / (1 + k1 r²)``
    (``k2`` unused) → [`Division`][pfields.Division] with ``k1``.

  GeoCalib's projections are pfields' exactly. Its undistortion of the radial models is a
  series (``1 − k1 r²``, ``+ (3k1² − k2) r⁴``), pfields' the exact inverse; the divisional
  model's undistortion is exact in both. A coefficient GeoCalib leaves unused must be 0
  here (it is refused, not dropped);
- its ``Gravity`` is a unit vector in the camera frame (x right, y down, z forward) that,
  despite the name, points **up**: ``Gravity.from_rp(roll, pitch) =
  (−sin r·cos p, −cos r·cos p, sin p)`` and latitudes are ``asin(ray · vec3d)``. This is
  pfields' world-up direction with the same roll and pitch (radians) and the same signs.

GeoCalib is batched: ``BaseCamera(data)`` takes ``data`` of shape ``(..., {6, 7, 8})``
(``[w, h, fx, fy, cx, cy, *dist]``, padded with zeros to 8) and ``Gravity(data)`` of shape
``(..., 3)`` (``geocalib/camera.py``, ``geocalib/gravity.py``).
[`batch_from_tensors`][pfields.interop.geocalib.batch_from_tensors] and
[`tensors_from_batch`][pfields.interop.geocalib.tensors_from_batch] convert those tensors
(``(B, P)`` and ``(B, 3)``; NumPy arrays or torch tensors) to and from a pfields batch in
the same namespace, dtype and device, differentiably: gradients flow from the tensors into
the batch's parameters and from the batch's parameters into the tensors. Sizes, focal
lengths and coefficients round trip bit for bit, principal points too unless adding 0.5
rounds (a ``cx`` below 0.5, or just below a power of two: then to one ulp), and roll and
pitch through the gravity vector to a few ulp (``1e-15`` rad).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array
from ..cameras import (
    BrownConrady,
    Camera,
    Division,
    IntrinsicCamera,
    Pinhole,
    check_camera,
    roll_pitch_from_up,
    up_direction,
)
from ..cameras.rotation import check_orientation
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError
from ._arrays import as_array, column, host, one_library, roll_pitch_of_up, whole_size

__all__ = [
    "GEOCALIB_MODELS",
    "batch_from_tensors",
    "camera_from_vector",
    "gravity_from_roll_pitch",
    "model_from_camera",
    "roll_pitch_from_gravity",
    "tensors_from_batch",
    "vector_from_camera",
]

#: GeoCalib's pixel centres are integers: pfields coordinate minus GeoCalib coordinate.
GEOCALIB_OFFSET = OPENCV_OFFSET

_PINHOLE = Pinhole.model  # GeoCalib's name of its pinhole is pfields' one
#: GeoCalib's camera model names (``geocalib.camera.camera_models``) and the distortion
#: coefficients each uses (``k1``, ``k2`` of the vector).
GEOCALIB_MODELS: dict[str, tuple[str, ...]] = {
    _PINHOLE: (),
    "simple_radial": ("k1",),
    "radial": ("k1", "k2"),
    "simple_divisional": ("k1",),
}


def camera_from_vector(
    vector: ArrayLike, *, model: str = _PINHOLE, roll: float = 0.0, pitch: float = 0.0
) -> IntrinsicCamera:
    """A pfields camera from a GeoCalib camera vector.

    Parameters
    ----------
    vector : array_like, shape (6,), (7,) or (8,)
        ``[w, h, fx, fy, cx, cy(, k1(, k2))]`` as in GeoCalib's ``Camera._data`` (e.g.
        ``result["camera"]._data[0].cpu().numpy()``); integer pixel centres.
    model : str, optional
        GeoCalib's model (``"pinhole"``, ``"simple_radial"``, ``"radial"``,
        ``"simple_divisional"``; e.g. ``type(result["camera"]).name()`` or the ``camera_model``
        you passed to GeoCalib). The coefficients the model does not use must be 0.
    roll, pitch : float, optional
        Radians, as GeoCalib's ``Gravity.rp`` (same signs as pfields').

    Returns
    -------
    IntrinsicCamera
        [`Pinhole`][pfields.Pinhole], [`BrownConrady`][pfields.BrownConrady] (``k1`` or
        ``k1, k2``) or [`Division`][pfields.Division] (``k1``): ``cx + 0.5``, ``cy + 0.5``;
        the same focal lengths, distortion, roll and pitch.

    Raises
    ------
    InvalidInputError
        For an unknown model, a wrong length, a non-integer size, or a coefficient the model
        does not use that is not 0.

    Examples
    --------
    >>> from pfields.interop import geocalib
    >>> cam = geocalib.camera_from_vector([640, 480, 500, 500, 319.5, 239.5, 0, 0], pitch=0.1)
    >>> cam.cx, cam.cy, cam.pitch
    (320.0, 240.0, 0.1)
    >>> cam = geocalib.camera_from_vector([640, 480, 500, 500, 319.5, 239.5, -0.1],
    ...                                   model="simple_radial")
    >>> type(cam).__name__, cam.k1, geocalib.model_from_camera(cam)
    ('BrownConrady', -0.1, 'simple_radial')
    """
    uses = GEOCALIB_MODELS.get(model) if isinstance(model, str) else None
    if uses is None:
        raise InvalidInputError(
            f"model must be one of GeoCalib's {', '.join(GEOCALIB_MODELS)}; got {model!r}"
        )
    v = np.asarray(as_float_array("vector", vector), dtype=np.float64)
    if v.shape not in ((6,), (7,), (8,)):
        raise InvalidInputError(
            "vector must have shape (6,), (7,) or (8,): [w, h, fx, fy, cx, cy(, k1(, k2))]; "
            f"got {v.shape}"
        )
    if not np.isfinite(v).all():
        raise InvalidInputError(f"vector must be finite; got {v.tolist()}")
    v = np.concatenate([v, np.zeros(8 - v.size)])
    coefficients = {"k1": float(v[6]), "k2": float(v[7])}
    unused = {n: c for n, c in coefficients.items() if n not in uses and c != 0}
    if unused:
        listed = ", ".join(f"{n} = {c:g}" for n, c in unused.items())
        raise InvalidInputError(
            f"vector: GeoCalib's {model} does not use {', '.join(unused)}; got {listed} "
            f"(pass the model it came from: model='simple_radial', 'radial' or "
            f"'simple_divisional')"
        )
    w, h = float(v[0]), float(v[1])
    if not (w.is_integer() and h.is_integer()):
        raise InvalidInputError(f"vector's width and height must be whole pixels; got {w}, {h}")
    args = (
        int(w),
        int(h),
        float(v[2]),
        float(v[3]),
        float(v[4]) + GEOCALIB_OFFSET,
        float(v[5]) + GEOCALIB_OFFSET,
    )
    r, p = check_orientation(roll, pitch)
    k1, k2 = coefficients["k1"], coefficients["k2"]  # unused ones are 0 here
    if model == _PINHOLE:
        return Pinhole(*args, roll=r, pitch=p)
    if model == "simple_divisional":
        return Division(*args, k1=k1, roll=r, pitch=p)
    return BrownConrady(*args, k1=k1, k2=k2, roll=r, pitch=p)


def model_from_camera(camera: Camera) -> str:
    """GeoCalib's name of the model of a pfields camera.

    Parameters
    ----------
    camera : Pinhole, BrownConrady or Division
        One camera or a batch. A Brown–Conrady camera may have ``k1, k2`` only.

    Returns
    -------
    str
        ``"pinhole"``, ``"simple_radial"`` (Brown–Conrady with ``k2 = 0``; for a batch,
        in every camera), ``"radial"`` or ``"simple_divisional"``: pass it with
        [`vector_from_camera`][pfields.interop.geocalib.vector_from_camera]'s vector to
        GeoCalib's ``camera_models``.

    Raises
    ------
    InvalidInputError
        For a Brown–Conrady camera with other terms than ``k1, k2``.
    InvalidTypeError
        For a camera of another model, or anything that is not a pfields camera.
    """
    cam = check_camera(camera)
    if isinstance(cam, Pinhole):
        return _PINHOLE
    if isinstance(cam, Division):
        return "simple_divisional"
    if isinstance(cam, BrownConrady):
        values = {p.name: host(getattr(cam, p.name)) for p in cam.parameters}
        others = {
            n: v[v != 0].flat[0]
            for n, v in values.items()
            if n not in ("k1", "k2") and np.any(v != 0)
        }
        if others:
            listed = ", ".join(f"{n} = {c:g}" for n, c in others.items())
            raise InvalidInputError(
                f"camera: GeoCalib's radial models have k1, k2 only; this BrownConrady camera "
                f"has {listed}"
            )
        return "radial" if np.any(values["k2"] != 0) else "simple_radial"
    raise InvalidTypeError(
        f"camera: GeoCalib has no model of a {type(cam).__name__} camera; it converts "
        "Pinhole, BrownConrady (k1, k2) and Division cameras"
    )


def vector_from_camera(camera: Camera) -> NDArray[np.float64]:
    """The GeoCalib camera vector of a pfields camera.

    Parameters
    ----------
    camera : Pinhole, BrownConrady or Division
        A Brown–Conrady camera may have ``k1, k2`` only
        ([`model_from_camera`][pfields.interop.geocalib.model_from_camera] names the model).

    Returns
    -------
    vector : ndarray, shape (8,)
        ``[w, h, fx, fy, cx − 0.5, cy − 0.5, k1, k2]`` (float64; ``k1 = k2 = 0`` for a
        pinhole, ``k2 = 0`` for a division camera). Roll and pitch are not part of it: use
        [`gravity_from_roll_pitch`][pfields.interop.geocalib.gravity_from_roll_pitch] or
        ``camera.roll``/``camera.pitch``.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        As [`model_from_camera`][pfields.interop.geocalib.model_from_camera].
    """
    model = model_from_camera(camera)
    assert isinstance(camera, IntrinsicCamera)
    if camera.batch_shape:
        raise InvalidInputError(
            f"camera: a batch of {len(camera)}; its vectors are tensors_from_batch(camera)"
        )
    c = camera
    k = [float(getattr(c, n)) for n in GEOCALIB_MODELS[model]]
    return np.array(
        [
            float(c.width),
            float(c.height),
            c.fx,
            c.fy,
            c.cx - GEOCALIB_OFFSET,
            c.cy - GEOCALIB_OFFSET,
            *(k + [0.0] * (2 - len(k))),
        ]
    )


def gravity_from_roll_pitch(roll: float, pitch: float) -> NDArray[np.float64]:
    """GeoCalib's ``Gravity.from_rp(roll, pitch).vec3d``.

    Parameters
    ----------
    roll, pitch : float
        Radians, in a camera's domain (``|roll| ≤ 2π``, ``|pitch| ≤ π/2``).

    Returns
    -------
    vec3d : ndarray, shape (3,)
        ``(−sin r·cos p, −cos r·cos p, sin p)``: the world-up direction in the camera frame,
        identical to [`pfields.up_direction`][pfields.up_direction].

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For angles outside those ranges, as every camera refuses them.
    """
    return up_direction(roll, pitch)


def roll_pitch_from_gravity(vec3d: ArrayLike) -> tuple[float, float]:
    """Roll and pitch (radians) of a GeoCalib gravity vector (its ``Gravity.rp``).

    Parameters
    ----------
    vec3d : array_like, shape (3,)
        GeoCalib's ``Gravity.vec3d`` (need not be unit length).

    Returns
    -------
    roll, pitch : float
        Radians; roll in ``(−π, π]``, pitch ``asin(z)`` in ``[−π/2, π/2]``. GeoCalib computes
        the roll with an ``asin`` and a branch; this is the same angle from ``atan2``.
    """
    g = np.asarray(as_float_array("vec3d", vec3d), dtype=np.float64)
    if g.shape != (3,) or not np.isfinite(g).all() or not np.any(g):
        raise InvalidInputError(f"vec3d must be a finite non-zero 3-vector; got {g.tolist()}")
    roll, pitch = roll_pitch_from_up(g / np.abs(g).max())  # its direction, without overflow
    return roll, pitch


def batch_from_tensors(
    camera: Any, gravity: Any = None, *, model: str = _PINHOLE
) -> IntrinsicCamera:
    """A pfields batch from GeoCalib's camera and gravity tensors.

    Parameters
    ----------
    camera : array, shape (B, P) or (P,)
        GeoCalib's ``Camera._data``: ``[w, h, fx, fy, cx, cy(, k1(, k2))]`` per row,
        ``P`` in {6, 7, 8}, integer pixel centres; a NumPy array or a torch tensor (float32
        or float64, any device; it may require grad). Every row has the same ``w, h``.
    gravity : array, shape (B, 3) or (3,), optional
        GeoCalib's ``Gravity._data`` (``vec3d``; need not be unit length), in the same
        namespace: the batch's roll and pitch. Default: level cameras (roll = pitch = 0).
    model : str, optional
        GeoCalib's model of the rows (as
        [`camera_from_vector`][pfields.interop.geocalib.camera_from_vector]).

    Returns
    -------
    IntrinsicCamera
        A [`Pinhole`][pfields.Pinhole], [`BrownConrady`][pfields.BrownConrady] or
        [`Division`][pfields.Division] batch of ``batch_shape (B,)`` (``()`` for one row:
        parameters 0-d arrays) whose parameters are the columns (``cx + 0.5``,
        ``cy + 0.5``) in the tensors' namespace, dtype and device, attached to their graph:
        ``perspective_field(batch)`` is differentiable in ``camera`` and ``gravity``.

    Raises
    ------
    InvalidInputError
        For an unknown model, a wrong shape, non-finite values, rows of different sizes or
        a size that is not whole, a coefficient the model does not use that is not 0, or a
        gravity of another batch size (the message names the index).
    InvalidTypeError
        For integer or complex tensors, or two array libraries.

    Examples
    --------
    >>> import numpy as np
    >>> from pfields.interop import geocalib
    >>> data = np.array([[640, 480, 500, 500, 319.5, 239.5, -0.1],
    ...                  [640, 480, 520, 520, 319.5, 239.5, 0.02]])
    >>> batch = geocalib.batch_from_tensors(data, model="simple_radial")
    >>> type(batch).__name__, batch.batch_shape, batch.k1.tolist(), batch.cx.tolist()
    ('BrownConrady', (2,), [-0.1, 0.02], [320.0, 320.0])
    """
    uses = GEOCALIB_MODELS.get(model) if isinstance(model, str) else None
    if uses is None:
        raise InvalidInputError(
            f"model must be one of GeoCalib's {', '.join(GEOCALIB_MODELS)}; got {model!r}"
        )
    data = as_array("camera", camera)
    shape = tuple(data.shape)
    if len(shape) not in (1, 2) or shape[-1] not in (6, 7, 8):
        raise InvalidInputError(
            "camera must have shape (B, P) or (P,) with P in {6, 7, 8}: rows "
            f"[w, h, fx, fy, cx, cy(, k1(, k2))]; got {shape}"
        )
    values = host(data)
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        raise InvalidInputError(
            f"camera must be finite; got {values[tuple(bad[0])]} at index {tuple(bad[0].tolist())}"
        )
    for i, name in enumerate(("k1", "k2"), 6):
        if name not in uses and shape[-1] > i and np.any(values[..., i] != 0):
            where = np.argwhere(np.atleast_1d(values[..., i] != 0))[0].tolist()
            raise InvalidInputError(
                f"camera: GeoCalib's {model} does not use {name} (column {i}); got "
                f"{np.atleast_1d(values[..., i])[tuple(where)]:g} in row {where[0]} (pass "
                "the model it came from: model='simple_radial', 'radial' or "
                "'simple_divisional')"
            )
    width = whole_size("camera", values[..., 0], "width (column 0)")
    height = whole_size("camera", values[..., 1], "height (column 1)")
    params: dict[str, Any] = {
        "fx": data[..., 2],
        "fy": data[..., 3],
        "cx": data[..., 4] + GEOCALIB_OFFSET,
        "cy": data[..., 5] + GEOCALIB_OFFSET,
    }
    for i, name in enumerate(uses, 6):
        params[name] = data[..., i] if shape[-1] > i else 0.0
    if gravity is not None:
        g = as_array("gravity", gravity)
        one_library(camera=data, gravity=g)
        if tuple(g.shape) != (*shape[:-1], 3):
            raise InvalidInputError(
                f"gravity must have shape {(*shape[:-1], 3)} (a 3-vector per camera row); got "
                f"{tuple(g.shape)}"
            )
        gv = host(g).reshape(-1, 3)
        zero = np.flatnonzero(~np.isfinite(gv).all(-1) | ~np.any(gv != 0, -1))
        if zero.size:
            raise InvalidInputError(
                f"gravity must be finite and non-zero; got {gv[zero[0]].tolist()} in row "
                f"{int(zero[0])}"
            )
        params["roll"], params["pitch"] = roll_pitch_of_up(g[..., 0], g[..., 1], g[..., 2])
    if model == _PINHOLE:
        return Pinhole(width, height, **params)
    if model == "simple_divisional":
        return Division(width, height, **params)
    return BrownConrady(width, height, **params)


def tensors_from_batch(camera: Camera, *, model: str | None = None) -> tuple[Any, Any]:
    """GeoCalib's camera and gravity tensors of a pfields camera or batch.

    Parameters
    ----------
    camera : Pinhole, BrownConrady or Division
        A batch (``batch_shape (B,)``) or one camera; a Brown–Conrady camera may have
        ``k1, k2`` only.
    model : str, optional
        GeoCalib's model to write (default
        [`model_from_camera`][pfields.interop.geocalib.model_from_camera]; ``"radial"``
        for a ``simple_radial`` batch gives the same rows).

    Returns
    -------
    camera : array, shape (B, 8) (or (8,))
        ``[w, h, fx, fy, cx − 0.5, cy − 0.5, k1, k2]`` per camera, as GeoCalib stores
        ``Camera._data`` (``k1 = k2 = 0`` for a pinhole, ``k2 = 0`` for the one-coefficient
        models): ``geocalib.camera.camera_models[model](camera)`` is the batch in GeoCalib.
    gravity : array, shape (B, 3) (or (3,))
        ``Gravity._data``: the world-up direction of each camera
        ([`pfields.up_direction`][pfields.up_direction]).

    Both in the parameters' namespace, dtype and device (NumPy float64 for a camera of
    numbers), attached to their autograd graph.

    Raises
    ------
    InvalidInputError, InvalidTypeError
        As [`model_from_camera`][pfields.interop.geocalib.model_from_camera]; for a
        ``model`` that cannot hold the camera.
    """
    own = model_from_camera(camera)
    assert isinstance(camera, IntrinsicCamera)
    if model is not None and model != own:
        if (own, model) != ("simple_radial", "radial"):
            raise InvalidInputError(
                f"model: GeoCalib's {model!r} cannot hold this {type(camera).__name__} "
                f"camera (its model is {own!r}; a simple_radial one may be written as 'radial')"
            )
        own = model
    xp = camera.xp
    c = camera
    columns = [
        column(c, float(c.width)),
        column(c, float(c.height)),
        column(c, c.fx),
        column(c, c.fy),
        column(c, c.cx) - GEOCALIB_OFFSET,
        column(c, c.cy) - GEOCALIB_OFFSET,
    ]
    for name in ("k1", "k2"):
        columns.append(column(c, getattr(c, name) if name in GEOCALIB_MODELS[own] else 0.0))
    return xp.stack(columns, axis=-1), camera.up_direction
