"""Benchmark: reprojection maps and remaps against OpenCV's undistortion, in one run.

    python benchmarks/reproject.py [--repeats 15]

For a Brown–Conrady camera (k1, k2, p1, p2, k3) and a Kannala–Brandt fisheye (k1…k4) at
640×480 and 1920×1080, undistorted to the pinhole with the same K (``pf.undistorted``):

- building the maps: ``pf.reproject_maps`` (float tables; with ``fixed_point=True``)
  against ``cv2.initUndistortRectifyMap`` / ``cv2.fisheye.initUndistortRectifyMap``
  (``CV_32FC1``; ``CV_16SC2``);
- applying them to an RGB uint8 image: ``maps.apply`` against ``cv2.remap`` with
  OpenCV's tables (linear);
- the one-call forms: ``pf.reproject`` against ``cv2.undistort`` /
  ``cv2.fisheye.undistortImage``;
- uprighting the fisheye (``pf.upright``: fisheye → fisheye; OpenCV has no peer).

OpenCV runs on one thread (the work per core; its thread pool's wake-ups dominate on a
shared machine otherwise) and, for the map builders, on its default thread count too.
"""

from __future__ import annotations

import argparse
import subprocess
from collections.abc import Callable

import cv2
import numpy as np
from _common import machine, median_ms, table

import pfields as pf


def opencv_k(camera: pf.IntrinsicCamera) -> np.ndarray:
    """OpenCV's K: pixel centres at integers, so the principal point moves by −0.5."""
    return np.array(
        [[camera.fx, 0.0, camera.cx - 0.5], [0.0, camera.fy, camera.cy - 0.5], [0.0, 0.0, 1.0]]
    )


def cases(width: int, height: int) -> list[tuple[str, pf.IntrinsicCamera, Callable[..., object]]]:
    f = 0.8 * width
    brown = pf.BrownConrady(
        width, height, f, f, width / 2, height / 2, k1=-0.2, k2=0.05, p1=1e-3, p2=-5e-4, k3=-0.01
    )
    fish = pf.KannalaBrandt(
        width, height, f / 2, f / 2, width / 2, height / 2, k1=0.03, k2=-0.01, k3=2e-3, k4=-5e-4
    )
    brown_dist = np.array([brown.k1, brown.k2, brown.p1, brown.p2, brown.k3])
    fish_dist = np.array([fish.k1, fish.k2, fish.k3, fish.k4])

    def brown_maps(m1type: int) -> object:
        k = opencv_k(brown)
        return cv2.initUndistortRectifyMap(k, brown_dist, None, k, (width, height), m1type)

    def fish_maps(m1type: int) -> object:
        k = opencv_k(fish)
        return cv2.fisheye.initUndistortRectifyMap(
            k, fish_dist, np.eye(3), k, (width, height), m1type
        )

    return [("Brown–Conrady", brown, brown_maps), ("Kannala–Brandt", fish, fish_maps)]


def image_of(camera: pf.Camera) -> np.ndarray:
    pano = pf.synthetic_panorama(1024, 512, seed=0)
    return pf.render(pano, camera).image


def measure(
    name: str, camera: pf.IntrinsicCamera, opencv_maps: Callable[..., object], repeats: int
) -> list[list[str]]:
    """Rows of one lens and size: pfields and OpenCV, each step."""
    target = pf.undistorted(camera)
    image = image_of(camera)
    k, size = opencv_k(camera), f"{camera.width}×{camera.height}"
    if name == "Brown–Conrady":
        dist = np.array([camera.k1, camera.k2, camera.p1, camera.p2, camera.k3])

        def opencv_once() -> object:
            return cv2.undistort(image, k, dist)
    else:
        dist = np.array([camera.k1, camera.k2, camera.k3, camera.k4])

        def opencv_once() -> object:
            return cv2.fisheye.undistortImage(image, k, dist, Knew=k)

    default_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    ours = pf.reproject_maps(camera, target)
    cv_x, cv_y = opencv_maps(cv2.CV_32FC1)  # type: ignore[misc]
    measured = {
        "maps (float)": (
            median_ms(lambda: pf.reproject_maps(camera, target), repeats),
            median_ms(lambda: opencv_maps(cv2.CV_32FC1), repeats),
        ),
        "maps (fixed point)": (
            median_ms(lambda: pf.reproject_maps(camera, target, fixed_point=True), repeats),
            median_ms(lambda: opencv_maps(cv2.CV_16SC2), repeats),
        ),
        "apply (remap, linear, RGB uint8)": (
            median_ms(lambda: ours.apply(image), repeats),
            median_ms(lambda: cv2.remap(image, cv_x, cv_y, cv2.INTER_LINEAR), repeats),
        ),
        "one call (pf.reproject / cv2 undistort)": (
            median_ms(lambda: pf.reproject(image, camera, target), repeats),
            median_ms(opencv_once, repeats),
        ),
    }
    cv2.setNumThreads(default_threads)
    threaded = median_ms(lambda: opencv_maps(cv2.CV_32FC1), repeats)
    rows = [
        [size, name, what, f"{ours_ms:.2f}", f"{cv_ms:.2f}", f"{ours_ms / cv_ms:.1f}"]
        for what, (ours_ms, cv_ms) in measured.items()
    ]
    rows.append([size, name, f"maps (float), OpenCV {default_threads} threads", "",
                 f"{threaded:.2f}", ""])  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=15)
    repeats = parser.parse_args().repeats
    rows = []
    for width, height in ((640, 480), (1920, 1080)):
        lenses = cases(width, height)
        for name, camera, opencv_maps in lenses:
            rows += measure(name, camera, opencv_maps, repeats)
        fish = lenses[1][1].replace(roll=0.2, pitch=0.3)
        level = pf.upright(fish)
        upright_ms = median_ms(lambda: pf.reproject_maps(fish, level), repeats)  # noqa: B023
        rows.append([f"{width}×{height}", "Kannala–Brandt", "upright maps (fisheye → fisheye)",
                     f"{upright_ms:.2f}", "—", ""])  # fmt: skip
    print(machine() + f", OpenCV {cv2.__version__} (1 thread unless said)")
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    print()
    print(table(["size", "lens", "step", "pfields ms", "OpenCV ms", "pfields / OpenCV"], rows))


if __name__ == "__main__":
    main()
