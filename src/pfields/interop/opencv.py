"""OpenCV intrinsic matrices ``K`` ↔ [`Pinhole`][pfields.Pinhole].

OpenCV puts pixel centres at integer coordinates (the first pixel's centre is ``(0, 0)``);
pfields puts them at ``+0.5`` (``pfields.conventions.OPENCV_OFFSET``). So
``cx_pfields = K[0, 2] + 0.5`` and ``cy_pfields = K[1, 2] + 0.5``; focal lengths are the same.
A skewed ``K`` (``K[0, 1] ≠ 0``) has no pfields pinhole and is refused.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array
from ..cameras import Pinhole
from ..conventions import OPENCV_OFFSET
from ..errors import InvalidInputError, InvalidTypeError

__all__ = ["camera_from_matrix", "matrix_from_camera"]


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
    k = np.array(as_float_array("matrix", matrix), dtype=np.float64)
    if k.shape != (3, 3):
        raise InvalidInputError(f"matrix must have shape (3, 3); got {k.shape}")
    if not np.isfinite(k).all():
        raise InvalidInputError(f"matrix must be finite; got {k.tolist()}")
    if k[2, 2] == 0:
        raise InvalidInputError(f"matrix[2, 2] must be non-zero; got {k.tolist()}")
    with np.errstate(all="ignore"):
        k = k / k[2, 2]
    if not np.isfinite(k).all():
        raise InvalidInputError(f"matrix / matrix[2, 2] must be finite; got {k.tolist()}")
    scale = max(abs(k[0, 0]), abs(k[1, 1]), 1.0)
    off = (abs(k[1, 0]), abs(k[2, 0]), abs(k[2, 1]))
    if max(off) > 1e-12 * scale:
        raise InvalidInputError(
            f"matrix must be upper triangular [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; got "
            f"{k.tolist()}"
        )
    if abs(k[0, 1]) > 1e-12 * scale:
        raise InvalidInputError(
            f"matrix has skew K[0, 1] = {k[0, 1]:g}; pfields pinholes have none"
        )
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise InvalidInputError(
            f"matrix must have positive focal lengths; got fx = {k[0, 0]:g}, fy = {k[1, 1]:g}"
        )
    return Pinhole(
        width,
        height,
        float(k[0, 0]),
        float(k[1, 1]),
        float(k[0, 2]) + OPENCV_OFFSET,
        float(k[1, 2]) + OPENCV_OFFSET,
        roll=roll,
        pitch=pitch,
    )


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
