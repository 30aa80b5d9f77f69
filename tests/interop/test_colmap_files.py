"""cameras.txt, cameras.bin and camera lines, against pycolmap's own reader and writer."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields.interop import colmap
from pfields.interop.colmap import COLMAP_MODEL_IDS, COLMAP_MODELS, ColmapCamera
from pfields.interop.colmap_files import (
    format_camera_line,
    load_colmap_camera,
    parse_camera_line,
    read_cameras,
    write_cameras,
)

pycolmap = pytest.importorskip("pycolmap")


def pycolmap_cameras(seed: int = 0) -> dict[int, object]:
    """One pycolmap camera of every model, ids 7, 8, ..., parameters with 17 digits."""
    rng = np.random.default_rng(seed)
    out = {}
    create = getattr(pycolmap.Camera, "create_from_model_id", None) or pycolmap.Camera.create
    for i, name in enumerate(COLMAP_MODEL_IDS):
        model = getattr(pycolmap.CameraModelId, name)
        camera = create(i + 7, model, 500.0 + rng.random(), 640, 480)
        params = np.array(camera.params)
        if name != "EQUIRECTANGULAR":
            params[3:] += rng.normal(size=params.size - 3) * 1e-3
        camera.params = params
        out[camera.camera_id] = camera
    return out


@pytest.fixture(scope="module")
def reconstruction(tmp_path_factory):
    """pycolmap's cameras.txt and cameras.bin of every model."""
    root = tmp_path_factory.mktemp("colmap")
    cameras = pycolmap_cameras()
    rec = pycolmap.Reconstruction()
    for camera in cameras.values():
        rec.add_camera(camera)
    (root / "txt").mkdir()
    (root / "bin").mkdir()
    rec.write_text(str(root / "txt"))
    rec.write_binary(str(root / "bin"))
    return root, cameras


def test_the_model_ids_are_pycolmaps():
    assert {
        name: int(getattr(pycolmap.CameraModelId, name)) for name in COLMAP_MODELS
    } == COLMAP_MODEL_IDS
    known = {m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"}
    assert set(COLMAP_MODEL_IDS) == known


@pytest.mark.parametrize("kind", ["txt", "bin"])
def test_pycolmaps_files_read_exactly(reconstruction, kind):
    root, cameras = reconstruction
    read = read_cameras(root / kind / f"cameras.{kind}")
    assert sorted(read) == sorted(cameras)
    for camera_id, camera in cameras.items():
        ours = read[camera_id]
        assert ours.model == camera.model.name
        assert (ours.width, ours.height) == (camera.width, camera.height)
        assert ours.params == tuple(camera.params)  # bit for bit


def test_our_files_are_read_by_pycolmap_exactly(reconstruction, tmp_path):
    root, _ = reconstruction
    ours = read_cameras(root / "bin" / "cameras.bin")
    write_cameras(tmp_path / "cameras.txt", ours)
    for name in ("images", "points3D"):
        (tmp_path / f"{name}.txt").write_text("")
    back = pycolmap.Reconstruction()
    back.read_text(str(tmp_path))
    for camera_id, camera in ours.items():
        assert back.cameras[camera_id].model.name == camera.model
        assert tuple(back.cameras[camera_id].params) == camera.params
    write_cameras(tmp_path / "cameras.bin", ours)
    # byte for byte what pycolmap writes, in both forms
    assert (tmp_path / "cameras.bin").read_bytes() == (root / "bin" / "cameras.bin").read_bytes()
    assert (tmp_path / "cameras.txt").read_bytes() == (root / "txt" / "cameras.txt").read_bytes()
    assert read_cameras(tmp_path / "cameras.txt") == ours
    assert read_cameras(tmp_path / "cameras.bin") == ours


def test_pfields_cameras_round_trip_through_both_files(tmp_path):
    cameras = {
        3: pf.BrownConrady(
            640, 480, 500.1, 501.3, 320.7, 239.2, k1=-0.12, k2=0.013, p1=1e-4, p2=-2e-4
        ),
        9: pf.KannalaBrandt(800, 600, 310.0, 310.0, 400.25, 300.5, k1=0.02, k2=-0.003),
        11: pf.Pinhole(320, 240, 200.0, 200.0, 160.0, 120.0),
    }
    for name in ("cameras.txt", "cameras.bin"):
        write_cameras(tmp_path / name, cameras)
        for camera_id, camera in cameras.items():
            assert load_colmap_camera(tmp_path / name, camera_id) == camera


def test_a_line_parses_with_or_without_its_id():
    line = "1 OPENCV 1920 1080 1400.5 1401 960 540 -0.1 0.01 0.0001 -0.0002"
    camera_id, camera = parse_camera_line(line)
    assert camera_id == 1
    assert camera == ColmapCamera(
        "OPENCV", 1920, 1080, (1400.5, 1401, 960, 540, -0.1, 0.01, 1e-4, -2e-4)
    )
    assert parse_camera_line(line[2:]) == (1, camera)
    assert format_camera_line(1, camera) == (
        "1 OPENCV 1920 1080 1400.5 1401 960 540 -0.10000000000000001 0.01 0.0001 "
        "-0.00020000000000000001"
    )  # COLMAP's %.17g
    cam = load_colmap_camera(line)
    assert cam == colmap.camera_from_colmap(*camera)
    assert (cam.fx, cam.k1, cam.p2) == (1400.5, -0.1, -2e-4)


def test_a_line_formats_exactly():
    values = (np.nextafter(500.0, 600.0), 1 / 3, 240.0, -1e-300)
    line = format_camera_line(2, ColmapCamera("SIMPLE_RADIAL", 640, 480, values))
    assert parse_camera_line(line)[1].params == values


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1 NOT_A_MODEL 640 480 1 2 3", "MODEL one of"),
        ("1 PINHOLE 640 480 500 500 320", "has 4 parameters"),
        ("1 PINHOLE 640 480 500 500 320 x", "numeric"),
        ("1 PINHOLE 640.5 480 500 500 320 240", "integer WIDTH"),
        ("", "CAMERA_ID MODEL"),
    ],
)
def test_bad_lines_say_what_a_line_is(line, message):
    with pytest.raises(pf.InvalidInputError, match=message):
        parse_camera_line(line)


def test_a_file_of_several_cameras_needs_an_id(tmp_path, reconstruction):
    root, cameras = reconstruction
    with pytest.raises(pf.InvalidInputError, match="choose one by id"):
        load_colmap_camera(root / "txt" / "cameras.txt")
    with pytest.raises(pf.InvalidInputError, match="no camera 99; its ids: 7, 8"):
        load_colmap_camera(root / "txt" / "cameras.txt", 99)
    one = load_colmap_camera(root / "txt" / "cameras.txt", 11)  # OPENCV
    assert one == colmap.camera_from_colmap(cameras[11])


@pytest.mark.parametrize(
    "data",
    [
        b"\x02\x00\x00\x00\x00\x00\x00\x00\x01\x00\x00\x00",  # truncated binary
        b"1 PINHOLE 64 48 50 50 32 24\n1 PINHOLE 64 48 50 50 32 24\n",  # id twice
        b"PINHOLE 64 48 50 50 32 24\n",  # a file line without its id
        b"\xff\xfe not text",
    ],
)
def test_bad_files_are_file_format_errors(tmp_path, data):
    path = tmp_path / "cameras.txt"
    path.write_bytes(data)
    with pytest.raises(pf.FileFormatError, match="not a COLMAP cameras file"):
        read_cameras(path)


def test_writing_refuses_bad_ids_and_values(tmp_path):
    with pytest.raises(pf.InvalidInputError, match="ids must lie"):
        write_cameras(tmp_path / "c.txt", {-1: ColmapCamera("PINHOLE", 4, 4, (1, 1, 2, 2))})
    with pytest.raises(pf.InvalidInputError, match="finite numbers"):
        write_cameras(
            tmp_path / "c.txt", {1: ColmapCamera("PINHOLE", 4, 4, (1, 1, 2, float("nan")))}
        )
    with pytest.raises(pf.InvalidTypeError):
        write_cameras(tmp_path / "c.txt", {"1": ColmapCamera("PINHOLE", 4, 4, (1, 1, 2, 2))})
    assert not list(tmp_path.iterdir())  # nothing half-written
