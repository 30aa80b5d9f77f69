"""OpenCV, from whichever of its wheels is installed, with one clear message if none is.

OpenCV ships as four wheels that all install the same ``cv2`` package:
``opencv-python``, ``opencv-python-headless``, ``opencv-contrib-python`` and
``opencv-contrib-python-headless``. Two of them in one environment overwrite each other's
files, and uninstalling either breaks ``import cv2``. So pfields does not depend on one:
``pip install "pfields[opencv]"`` adds ``opencv-python-headless``, and an environment that
already has another variant (GeoCalib brings ``opencv-python``) installs plain ``pfields``.
Every module that needs OpenCV gets it from [`opencv`][pfields._opencv.opencv]
(``tests/test_architecture.py`` checks that no other module imports ``cv2`` itself).
"""

from __future__ import annotations

from typing import Any

from .errors import MissingDependencyError

__all__ = ["OPENCV_HINT", "opencv"]

#: What to install when ``cv2`` is missing.
OPENCV_HINT = (
    "pfields needs OpenCV (the cv2 module) for images, transforms, rendering and pictures: "
    'install it with `pip install "pfields[opencv]"` (opencv-python-headless), or install '
    "one of opencv-python, opencv-contrib-python or opencv-contrib-python-headless — only "
    "one OpenCV wheel per environment"
)


def opencv() -> Any:
    """The ``cv2`` module; an ``ImportError`` that says what to install if it is missing.

    Returns
    -------
    module
        ``cv2``, imported on first use (``import pfields`` does not load it).

    Raises
    ------
    MissingDependencyError
        With [`OPENCV_HINT`][pfields._opencv.OPENCV_HINT] (``extra = "opencv"``) when no
        OpenCV wheel is installed (the original error is its ``__cause__``); an
        ``ImportError``.
    """
    try:
        import cv2
    except ImportError as error:
        raise MissingDependencyError(OPENCV_HINT, extra="opencv") from error
    return cv2
