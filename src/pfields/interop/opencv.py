"""OpenCV cameras ↔ pfields: intrinsic matrices ``K`` and distortion coefficients.

OpenCV puts pixel centres at integer coordinates (the first pixel's centre is ``(0, 0)``);
pfields puts them at ``+0.5`` (``pfields.conventions.OPENCV_OFFSET``). So
``cx_pfields = K[0, 2] + 0.5`` and ``cy_pfields = K[1, 2] + 0.5``; focal lengths and
distortion coefficients are the same (they act on normalised coordinates). A skewed ``K``
(``K[0, 1] ≠ 0``) has no pfields camera and is refused.

- ``K`` alone ↔ [`Pinhole`][pfields.Pinhole]
  ([`camera_from_matrix`][pfields.interop.opencv.camera_from_matrix],
  [`matrix_from_camera`][pfields.interop.opencv.matrix_from_camera]);
- ``K`` and ``distCoeffs`` of 4, 5, 8, 12 (or 14 with ``τx = τy = 0``) coefficients
  ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4]]])`` ↔
  [`BrownConrady`][pfields.BrownConrady] (the dataclass fields are in OpenCV's order);
- ``K`` and ``cv2.fisheye``'s ``D = (k1, k2, k3, k4)`` ↔
  [`KannalaBrandt`][pfields.KannalaBrandt]

([`camera_from_opencv`][pfields.interop.opencv.camera_from_opencv],
[`opencv_from_camera`][pfields.interop.opencv.opencv_from_camera]). pfields marks the pixels
beyond a lens's fold (where the distortion stops growing with the radius) invalid;
``cv2.undistortPoints`` returns a point there anyway, which does not project back to the
pixel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array
from ..cameras import BrownConrady, Camera, IntrinsicCamera, KannalaBrandt, Pinhole, check_camera
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError

__all__ = [
    "OPENCV_DISTORTION_LENGTHS",
    "camera_from_matrix",
    "camera_from_opencv",
    "matrix_from_camera",
    "opencv_from_camera",
]

#: The lengths of ``distCoeffs`` OpenCV's calib3d accepts (14: with a tilted sensor).
OPENCV_DISTORTION_LENGTHS = (4, 5, 8, 12, 14)
#: The dataclass fields of [`BrownConrady`][pfields.BrownConrady] in ``distCoeffs`` order.
_BROWN_CONRADY = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")
#: The fields of [`KannalaBrandt`][pfields.KannalaBrandt] in ``cv2.fisheye``'s ``D`` order.
_KANNALA_BRANDT = ("k1", "k2", "k3", "k4")


def camera_from_matrix(
    matrix: ArrayLike, width: int, height: int, *, roll: float = 0.0, pitch: float = 0.0
) -> Pinhole:
    """A pfields pinhole from an OpenCV intrinsic matrix.

    Parameters
    ----------
    matrix : array_like, shape (3, 3)
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in OpenCV pixel coordinates (integer
        pixel centres), as returned by ``cv2.calibrateCamera``. A matrix scaled so that
        ``K[2, 2] ≠ 1`` is normalised first.
    width, height : int
        Image size in pixels (OpenCV's ``K`` does not carry it).
    roll, pitch : float, optional
        Orientation to gravity in radians (pfields conventions).

    Returns
    -------
    Pinhole
        With ``cx = K[0, 2] + 0.5``, ``cy = K[1, 2] + 0.5``.

    Raises
    ------
    InvalidInputError
        For a matrix that is not an upper-triangular, skew-free intrinsic matrix with
        positive focal lengths.

    Examples
    --------
    >>> import numpy as np
    >>> from pfields.interop import opencv
    >>> K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    >>> cam = opencv.camera_from_matrix(K, 640, 480)
    >>> cam.cx, cam.cy
    (320.0, 240.0)
    """
    fx, fy, cx, cy = _intrinsics(matrix)
    return Pinhole(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch)


def matrix_from_camera(camera: Pinhole) -> NDArray[np.float64]:
    """The OpenCV intrinsic matrix of a pfields pinhole.

    Parameters
    ----------
    camera : Pinhole

    Returns
    -------
    K : ndarray, shape (3, 3)
        ``[[fx, 0, cx − 0.5], [0, fy, cy − 0.5], [0, 0, 1]]`` (integer pixel centres).
        Roll and pitch are not part of ``K``; read them from the camera.
    """
    if not isinstance(camera, Pinhole):
        raise InvalidTypeError(
            f"camera must be a Pinhole (OpenCV's K is a pinhole); got {type(camera).__name__}"
        )
    k: NDArray[np.float64] = camera.intrinsic_matrix.copy()
    k[0, 2] -= OPENCV_OFFSET
    k[1, 2] -= OPENCV_OFFSET
    return k


def camera_from_opencv(
    K: ArrayLike,
    dist: ArrayLike | None,
    width: int,
    height: int,
    *,
    fisheye: bool = False,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> IntrinsicCamera:
    """A pfields camera from OpenCV's ``K`` and distortion coefficients.

    Parameters
    ----------
    K : array_like, shape (3, 3)
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in OpenCV pixel coordinates (integer
        pixel centres), as returned by ``cv2.calibrateCamera`` / ``cv2.fisheye.calibrate``.
    dist : array_like or None
        ``distCoeffs`` of 4, 5, 8, 12 or 14 values (any shape with that many elements, e.g.
        OpenCV's ``(1, 5)``), or for ``fisheye=True`` the 4 values of ``D``. ``None`` or an
        empty array: no distortion.
    width, height : int
        Image size in pixels (OpenCV's parameters do not carry it).
    fisheye : bool, optional
        ``dist`` is ``cv2.fisheye``'s ``D`` (the Kannala–Brandt model).
    roll, pitch : float, optional
        Orientation to gravity in radians (pfields conventions).

    Returns
    -------
    IntrinsicCamera
        A [`BrownConrady`][pfields.BrownConrady] camera for ``distCoeffs`` (a
        [`Pinhole`][pfields.Pinhole] when ``dist`` is ``None`` or empty), a
        [`KannalaBrandt`][pfields.KannalaBrandt] camera for ``fisheye=True``; with
        ``cx = K[0, 2] + 0.5``, ``cy = K[1, 2] + 0.5``.

    Raises
    ------
    InvalidInputError
        For a ``K`` that is not a skew-free intrinsic matrix with positive focal lengths, a
        ``dist`` of another length, non-finite coefficients, or the tilted-sensor terms
        ``τx, τy`` of a 14-coefficient ``dist`` not zero (pfields has no tilted sensor).

    Examples
    --------
    >>> import numpy as np
    >>> from pfields.interop import opencv
    >>> K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])
    >>> cam = opencv.camera_from_opencv(K, [-0.1, 0.01, 0.0, 0.0, 0.0], 640, 480)
    >>> type(cam).__name__, cam.cx, cam.k1, cam.k2
    ('BrownConrady', 320.0, -0.1, 0.01)
    >>> K2, dist, fisheye = opencv.opencv_from_camera(cam)
    >>> dist.tolist(), fisheye
    ([-0.1, 0.01, 0.0, 0.0], False)
    """
    fx, fy, cx, cy = _intrinsics(K, "K")
    d = np.zeros(0) if dist is None else np.asarray(as_float_array("dist", dist), np.float64)
    d = d.reshape(-1)
    if not np.isfinite(d).all():
        raise InvalidInputError(f"dist must be finite; got {d.tolist()}")
    if fisheye:
        if d.size not in (0, 4):
            raise InvalidInputError(
                f"dist of a fisheye (cv2.fisheye's D) must have 4 values (k1, k2, k3, k4); "
                f"got {d.size}"
            )
        own = dict(zip(_KANNALA_BRANDT, (float(v) for v in d), strict=False))
        return KannalaBrandt(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch, **own)
    if d.size == 0:
        return Pinhole(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch)
    if d.size not in OPENCV_DISTORTION_LENGTHS:
        raise InvalidInputError(
            f"dist must have 4, 5, 8, 12 or 14 values (OpenCV's distCoeffs); got {d.size}"
        )
    if d.size == 14:
        if d[12] != 0 or d[13] != 0:
            raise InvalidInputError(
                f"dist's tilted-sensor terms (tauX, tauY) must be 0: pfields has no tilted "
                f"sensor model; got {d[12]:g}, {d[13]:g}"
            )
        d = d[:12]
    own = dict(zip(_BROWN_CONRADY, (float(v) for v in d), strict=False))
    return BrownConrady(width, height, fx, fy, cx, cy, roll=roll, pitch=pitch, **own)


def opencv_from_camera(
    camera: Camera,
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """OpenCV's ``K``, distortion coefficients and fisheye flag of a pfields camera.

    Parameters
    ----------
    camera : Pinhole, BrownConrady or KannalaBrandt

    Returns
    -------
    K : ndarray, shape (3, 3)
        ``[[fx, 0, cx − 0.5], [0, fy, cy − 0.5], [0, 0, 1]]`` (integer pixel centres).
    dist : ndarray, shape (n,)
        For a Brown–Conrady camera the shortest ``distCoeffs`` (4, 5, 8 or 12 values) that
        holds every non-zero coefficient; for a Kannala–Brandt camera ``D`` (4 values); for
        a pinhole an empty array (which every OpenCV function takes as no distortion).
    fisheye : bool
        Whether ``dist`` is for ``cv2.fisheye`` (Kannala–Brandt).

    Roll and pitch are not part of OpenCV's intrinsics; read them from the camera.

    Raises
    ------
    InvalidTypeError
        For a camera of another model (OpenCV's calib3d has none of it; see
        [`pfields.interop.colmap`][pfields.interop.colmap] for the others), or anything that
        is not a pfields camera.
    """
    cam = check_camera(camera)
    if isinstance(cam, Pinhole):
        return matrix_from_camera(cam), np.zeros(0), False
    if not isinstance(cam, BrownConrady | KannalaBrandt):
        raise InvalidTypeError(
            f"camera: OpenCV's calib3d has no model of a {type(cam).__name__} camera; it "
            "converts Pinhole, BrownConrady and KannalaBrandt cameras"
        )
    k = np.array(
        [[cam.fx, 0.0, cam.cx - OPENCV_OFFSET], [0.0, cam.fy, cam.cy - OPENCV_OFFSET], [0, 0, 1]]
    )
    if isinstance(cam, KannalaBrandt):
        return k, np.array([getattr(cam, n) for n in _KANNALA_BRANDT], dtype=np.float64), True
    d = np.array([getattr(cam, n) for n in _BROWN_CONRADY], dtype=np.float64)
    used = int(np.flatnonzero(d)[-1]) + 1 if d.any() else 0
    n = next(n for n in OPENCV_DISTORTION_LENGTHS if n >= used)
    return k, d[:n], False


def _intrinsics(matrix: ArrayLike, name: str = "matrix") -> tuple[float, float, float, float]:
    """``fx, fy, cx, cy`` in pfields pixels of a validated OpenCV ``K`` (argument ``name``)."""
    k = np.array(as_float_array(name, matrix), dtype=np.float64)
    if k.shape != (3, 3):
        raise InvalidInputError(f"{name} must have shape (3, 3); got {k.shape}")
    if not np.isfinite(k).all():
        raise InvalidInputError(f"{name} must be finite; got {k.tolist()}")
    if k[2, 2] == 0:
        raise InvalidInputError(f"{name}[2, 2] must be non-zero; got {k.tolist()}")
    with np.errstate(all="ignore"):
        k = k / k[2, 2]
    if not np.isfinite(k).all():
        raise InvalidInputError(f"{name} / {name}[2, 2] must be finite; got {k.tolist()}")
    scale = max(abs(k[0, 0]), abs(k[1, 1]), 1.0)
    off = (abs(k[1, 0]), abs(k[2, 0]), abs(k[2, 1]))
    if max(off) > 1e-12 * scale:
        raise InvalidInputError(
            f"{name} must be upper triangular [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; got "
            f"{k.tolist()}"
        )
    if abs(k[0, 1]) > 1e-12 * scale:
        raise InvalidInputError(
            f"{name} has skew K[0, 1] = {k[0, 1]:g}; pfields pinholes have none"
        )
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise InvalidInputError(
            f"{name} must have positive focal lengths; got fx = {k[0, 0]:g}, fy = {k[1, 1]:g}"
        )
    return (
        float(k[0, 0]),
        float(k[1, 1]),
        float(k[0, 2]) + OPENCV_OFFSET,
        float(k[1, 2]) + OPENCV_OFFSET,
    )
