"""OpenCV FileStorage camera files, against cv2.FileStorage reading and writing them."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields.interop.opencv import opencv_from_camera
from pfields.interop.opencv_files import opencv_camera_text, read_opencv_camera, write_opencv_camera

cv2 = pytest.importorskip("cv2")

CAMERAS = [
    pf.Pinhole(640, 480, 500.123456789, 501.1, 320.3, 241.7, roll=0.1, pitch=-0.2),
    pf.BrownConrady(640, 480, 500.1, 500.1, 319.9, 240.2, k1=-0.1234567890123, k2=0.01, p1=1e-4),
    pf.BrownConrady(1920, 1080, 1400.0, 1400.0, 960.5, 540.5, k1=-0.1, k3=1e-3, k4=0.01, s2=1e-5),
    pf.KannalaBrandt(800, 600, 310.0, 311.0, 400.25, 300.5, k1=0.02, k2=-0.003, k4=1e-5, pitch=0.3),
]
SUFFIXES = [".yml", ".yaml", ".json"]


def cv2_read(path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        width = int(fs.getNode("image_width").real())
        height = int(fs.getNode("image_height").real())
        k = fs.getNode("camera_matrix").mat()
        dist = fs.getNode("distortion_coefficients").mat()  # None when absent
        dist = np.zeros(0) if dist is None else dist
        fisheye = fs.getNode("fisheye_model")
        return width, height, k, dist, (not fisheye.empty()) and fisheye.real() != 0
    finally:
        fs.release()


@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: type(c).__name__)
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_cv2_reads_what_we_write_exactly(tmp_path, camera, suffix):
    path = write_opencv_camera(tmp_path / f"camera{suffix}", camera)
    width, height, k, dist, fisheye = cv2_read(path)
    k_ref, dist_ref, fisheye_ref = opencv_from_camera(camera)
    assert (width, height) == (camera.width, camera.height)
    np.testing.assert_array_equal(k, k_ref)  # bit for bit
    np.testing.assert_array_equal(dist.reshape(-1), dist_ref)
    assert fisheye == fisheye_ref
    assert read_opencv_camera(path) == camera  # with roll and pitch


@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: type(c).__name__)
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_we_read_what_cv2_writes_exactly(tmp_path, camera, suffix):
    k, dist, fisheye = opencv_from_camera(camera)
    path = tmp_path / f"calibration{suffix}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("calibration_time", "Thu Dec 24 2026")  # what the samples write around it
    fs.write("nr_of_frames", 12)
    fs.write("image_width", camera.width)
    fs.write("image_height", camera.height)
    if fisheye:
        fs.write("fisheye_model", 1)
    fs.write("camera_matrix", k)
    if dist.size:
        fs.write("distortion_coefficients", dist.reshape(-1, 1))
    fs.write("avg_reprojection_error", 0.31)
    fs.write("image_points", np.random.default_rng(0).random((40, 2)))
    fs.release()
    assert read_opencv_camera(path) == camera.replace(roll=0.0, pitch=0.0)


def test_yaml_and_json_text_hold_the_same_camera(tmp_path):
    camera = CAMERAS[1]
    for form in ("yaml", "json"):
        text = opencv_camera_text(camera, form=form)
        path = tmp_path / f"c.{form}"
        path.write_text(text)
        assert read_opencv_camera(path) == camera
    assert opencv_camera_text(camera).startswith("%YAML:1.0\n")


def test_a_model_opencv_lacks_is_refused():
    with pytest.raises(pf.InvalidTypeError, match="OpenCV"):
        opencv_camera_text(pf.UnifiedSpherical(64, 48, 40.0, 40.0, 32.0, 24.0, xi=0.5))


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("%YAML:1.0\n---\nimage_width: 640\n", "no image_height, camera_matrix"),
        ("not yaml at all", "no %YAML header"),
        ('{"image_width": 640, "image_height": 480, "camera_matrix": [1, 2]}', "opencv-matrix"),
        (
            "%YAML:1.0\nimage_width: 64\nimage_height: 48\ncamera_matrix: !!opencv-matrix\n"
            "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1, 2 ]\n",
            "needs 9 numbers",
        ),
        (
            "%YAML:1.0\nimage_width: 64\nimage_height: 48\ncamera_matrix: !!opencv-matrix\n"
            "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 50, 1, 31.5, 0, 50, 23.5, 0, 0, 1 ]\n",
            "skew",
        ),
        ("[1, 2]", "neither JSON"),
    ],
)
def test_bad_files_say_why(tmp_path, text, reason):
    path = tmp_path / "bad.yml"
    path.write_text(text)
    with pytest.raises(pf.FileFormatError, match="not an OpenCV camera file") as info:
        read_opencv_camera(path)
    assert reason in str(info.value) or reason.lower() in str(info.value).lower()
