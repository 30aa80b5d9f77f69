"""A whole cameras.txt / cameras.bin in one call, as pfields batches, against pycolmap.

pycolmap writes a reconstruction of many cameras (every model, two image sizes, ids out
of order); pfields reads it into batches, each camera equal to the one pycolmap holds bit
for bit, and writes it back byte for byte. Batches pfields makes are read by pycolmap
exactly.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

import pfields as pf
from pfields.interop import colmap
from pfields.interop.colmap import COLMAP_MODEL_IDS, ColmapCamera
from pfields.interop.colmap_files import (
    CameraGroup,
    ColmapCameras,
    GroupKey,
    load_colmap_cameras,
    read_cameras,
    write_cameras,
)

pycolmap = pytest.importorskip("pycolmap")

SIZES = ((640, 480), (1920, 1080))


def _pycolmap_reconstruction(seed: int = 0):
    """Three cameras of every model and size in a pycolmap reconstruction, ids shuffled."""
    rng = np.random.default_rng(seed)
    create = getattr(pycolmap.Camera, "create_from_model_id", None) or pycolmap.Camera.create
    rec = pycolmap.Reconstruction()
    ids = rng.permutation(np.arange(1, 3 * len(COLMAP_MODEL_IDS) * len(SIZES) + 1)) * 7
    k = 0
    for name in COLMAP_MODEL_IDS:
        for width, height in SIZES:
            for _ in range(3):
                model = getattr(pycolmap.CameraModelId, name)
                camera = create(int(ids[k]), model, 400 + 300 * rng.random(), width, height)
                params = np.array(camera.params)
                if name != "EQUIRECTANGULAR":
                    params[3:] += rng.normal(size=params.size - 3) * 1e-3
                    if name == "EUCM":
                        params[4] = abs(params[4])  # alpha in [0, 1]
                    if name in ("OPENCV", "RADIAL") and k % 3 == 0:
                        params[-2:] = 0.0  # a zero COLMAP still writes as its own model
                camera.params = params
                rec.add_camera(camera)
                k += 1
    return rec


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """pycolmap's cameras.txt and cameras.bin of the reconstruction."""
    root = tmp_path_factory.mktemp("colmap")
    rec = _pycolmap_reconstruction()
    for kind in ("txt", "bin"):
        (root / kind).mkdir()
    rec.write_text(str(root / "txt"))
    rec.write_binary(str(root / "bin"))
    return root, rec


@pytest.mark.parametrize("kind", ["txt", "bin"])
def test_a_file_reads_into_batches_by_model_and_size(written, kind):
    root, rec = written
    cams = load_colmap_cameras(root / kind / f"cameras.{kind}")
    assert len(cams) == len(COLMAP_MODEL_IDS) * len(SIZES)
    seen = set()
    for key, group in cams.items():
        assert isinstance(key, GroupKey)
        assert isinstance(group, CameraGroup)
        assert group.cameras.batch_shape == (len(group.ids),) == (3,)
        assert (group.cameras.width, group.cameras.height) == (key.width, key.height)
        for camera_id, camera in zip(group.ids, group.cameras, strict=True):
            theirs = rec.cameras[camera_id]
            assert theirs.model.name == key.model
            # the pfields camera of exactly pycolmap's parameters, and back to them bit for bit
            assert camera == colmap.camera_from_colmap(theirs)
            back = colmap.camera_to_colmap(camera, model=key.model)
            assert back == ColmapCamera(key.model, *key[1:], tuple(theirs.params))
            seen.add(camera_id)
    assert seen == set(rec.cameras)
    flat = cams.by_id()
    assert list(flat) == sorted(rec.cameras)
    assert all(flat[i] == colmap.camera_from_colmap(c) for i, c in rec.cameras.items())


@pytest.mark.parametrize("kind", ["txt", "bin"])
def test_batches_write_back_byte_for_byte(written, tmp_path, kind):
    root, _ = written
    theirs = root / kind / f"cameras.{kind}"
    cams = load_colmap_cameras(theirs)
    for form in ("txt", "bin"):  # either form read, both forms written as pycolmap writes
        write_cameras(tmp_path / f"cameras.{form}", cams)
        mine = (tmp_path / f"cameras.{form}").read_bytes()
        assert mine == (root / form / f"cameras.{form}").read_bytes()


def test_pycolmap_reads_the_batches_pfields_makes_exactly(tmp_path):
    rng = np.random.default_rng(3)
    lenses = pf.stack(
        [
            pf.BrownConrady(800, 600, *rng.uniform(300, 700, 2), *rng.uniform(390, 410, 2),
                            k1=rng.normal() * 0.1, k2=rng.normal() * 0.01,
                            p1=rng.normal() * 1e-3, p2=rng.normal() * 1e-3)
            for _ in range(5)
        ]
    )  # fmt: skip
    fisheyes = pf.stack(
        [
            pf.KannalaBrandt(640, 480, f, f, 320.5, 239.5, k1=0.02, k2=-0.003 * f / 300)
            for f in rng.uniform(200, 400, 4)
        ]
    )
    cams = ColmapCameras(
        {
            GroupKey("OPENCV", 800, 600): CameraGroup((5, 1, 9, 2, 30), lenses),
            GroupKey("RADIAL_FISHEYE", 640, 480): CameraGroup((4, 7, 3, 8), fisheyes),
        }
    )
    for kind in ("txt", "bin"):
        out = tmp_path / kind
        out.mkdir()
        write_cameras(out / f"cameras.{kind}", cams)
        for name in ("images", "points3D"):
            (out / f"{name}.{kind}").write_bytes(b"" if kind == "txt" else bytes(8))
        rec = pycolmap.Reconstruction()
        getattr(rec, f"read_{'text' if kind == 'txt' else 'binary'}")(str(out))
        assert sorted(rec.cameras) == sorted(cams.by_id())
        for key, group in cams.items():
            for camera_id, camera in zip(group.ids, group.cameras, strict=True):
                theirs = rec.cameras[camera_id]
                assert theirs.model.name == key.model
                assert (theirs.width, theirs.height) == (key.width, key.height)
                mine = colmap.camera_to_colmap(camera, model=key.model).params
                assert tuple(theirs.params) == mine  # bit for bit
        back = load_colmap_cameras(out / f"cameras.{kind}")
        assert back.by_id() == cams.by_id()
        assert [(k, g.ids) for k, g in back.items()] == [
            (k, tuple(sorted(g.ids))) for k, g in cams.items()
        ]  # groups of COLMAP's order: ids increasing


def test_batches_take_the_namespace_of_like():
    torch = pytest.importorskip("torch")
    cameras = {
        2: ColmapCamera("SIMPLE_RADIAL", 64, 48, (50.0, 32.0, 24.0, -0.1)),
        1: ColmapCamera("SIMPLE_RADIAL", 64, 48, (51.0, 32.5, 24.0, 0.05)),
    }
    like = torch.zeros((), dtype=torch.float64)
    cams = ColmapCameras.from_colmap(cameras, pitch=0.2, like=like)
    group = cams["SIMPLE_RADIAL", 64, 48]
    assert group.ids == (2, 1)
    assert isinstance(group.cameras.fx, torch.Tensor)
    assert group.cameras.fx.dtype == torch.float64
    assert group.cameras[1] == colmap.camera_from_colmap(*cameras[1], pitch=0.2)
    assert cams.to_colmap() == dict(sorted(cameras.items()))


def test_the_result_is_a_mapping_of_groups():
    cams = ColmapCameras.from_colmap({4: ColmapCamera("PINHOLE", 64, 48, (50.0, 50, 32, 24))})
    assert ("PINHOLE", 64, 48) in cams
    assert GroupKey("PINHOLE", 64, 48) in cams
    assert "PINHOLE" not in cams
    assert ("PINHOLE", 64, 49) not in cams
    assert len(cams) == 1
    assert dict(cams) == {GroupKey("PINHOLE", 64, 48): cams["PINHOLE", 64, 48]}
    with pytest.raises(pf.InvalidTypeError, match="cameras must map ids"):
        ColmapCameras.from_colmap([ColmapCamera("PINHOLE", 64, 48, (50.0, 50, 32, 24))])


def test_cameras_of_one_pfields_model_but_two_colmap_models_stay_apart():
    cameras = {
        1: ColmapCamera("OPENCV", 64, 48, (50.0, 50.0, 32.0, 24.0, -0.1, 0.01, 0.0, 0.0)),
        2: ColmapCamera("RADIAL", 64, 48, (50.0, 32.0, 24.0, -0.1, 0.01)),
    }
    cams = ColmapCameras.from_colmap(cameras)
    assert list(cams) == [("OPENCV", 64, 48), ("RADIAL", 64, 48)]
    # the same pfields camera, written back as each one's own COLMAP model
    assert cams.by_id()[1] == cams.by_id()[2]
    assert cams.to_colmap() == cameras


def test_a_batch_its_group_model_cannot_hold_is_refused_by_id(tmp_path):
    batch = pf.stack([pf.BrownConrady(64, 48, 50, 50, 32, 24, k1=k) for k in (0.1, 0.2)])
    batch = batch.replace(p1=np.array([0.0, 1e-3]))
    cams = ColmapCameras({GroupKey("RADIAL", 64, 48): CameraGroup((4, 6), batch)})
    with pytest.raises(pf.InvalidInputError, match=r"camera 6: .*RADIAL cannot represent.*p1"):
        write_cameras(tmp_path / "cameras.txt", cams)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("groups", "message"),
    [
        ({("PINHOLE", 64, 48): (1, 2)}, "CameraGroup"),
        ({GroupKey("PINHOLE", 64, 48): CameraGroup((1,), "batch")}, "CameraGroup"),
        ({GroupKey("PINHOLE", 64, 48): CameraGroup((1, 2, 3), "two")}, "CameraGroup"),
    ],
)
def test_the_result_type_refuses_what_is_not_a_group(groups, message):
    with pytest.raises(pf.InvalidTypeError, match=message):
        ColmapCameras(groups)


def test_the_result_type_checks_its_groups():
    two = pf.stack([pf.Pinhole(64, 48, 50, 50, 32, 24)] * 2)
    with pytest.raises(pf.InvalidInputError, match="3 ids for a camera batch of shape"):
        ColmapCameras({GroupKey("PINHOLE", 64, 48): CameraGroup((1, 2, 3), two)})
    with pytest.raises(pf.InvalidInputError, match="its cameras are 64×48"):
        ColmapCameras({GroupKey("PINHOLE", 32, 48): CameraGroup((1, 2), two)})
    with pytest.raises(pf.InvalidInputError, match="ids repeated"):
        ColmapCameras(
            {
                GroupKey("PINHOLE", 64, 48): CameraGroup((1, 2), two),
                GroupKey("SIMPLE_PINHOLE", 64, 48): CameraGroup((2, 3), two),
            }
        )


def _binary(*records: tuple[int, int, int, int, tuple[float, ...]], count: int | None = None):
    out = [struct.pack("<Q", len(records) if count is None else count)]
    for camera_id, model_id, width, height, params in records:
        out.append(struct.pack("<IiQQ", camera_id, model_id, width, height))
        out.append(struct.pack(f"<{len(params)}d", *params))
    return b"".join(out)


PINHOLE = (1, 64, 48, (50.0, 50.0, 32.0, 24.0))  # model id, width, height, params


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (_binary(count=10**12), r"byte 0: the file declares 1000000000000 cameras; its 8 bytes"),
        (_binary((5, *PINHOLE), count=2), r"byte 0: the file declares 2 cameras; its 64 bytes"),
        (
            _binary((5, *PINHOLE))[:-3],
            r"byte 32: the 4 parameters of camera 5 \(PINHOLE\) are trunc",
        ),
        (
            _binary((5, *PINHOLE), (6, 1, 64, 48, (1.0,) * 3)),
            r"byte 88: the 4 parameters of camera 6",
        ),
        (
            _binary((5, *PINHOLE), (6, 99, 64, 48, (1.0,) * 4)),
            r"byte 68: camera 6 has an unknown model id 99",
        ),
        (_binary((5, *PINHOLE), (5, *PINHOLE)), r"byte 64: camera 5 again \(first at byte 8\)"),
        (_binary((5, *PINHOLE)) + b"\0", r"byte 64: 1 bytes after the last camera"),
        (b"\x01\x00", r"byte 0: the camera count needs 8 bytes"),
        (
            b"# c\n1 PINHOLE 64 48 50 50 32 24\n1 PINHOLE 64 48 50 50 32 24\n",
            r"line 3: camera 1 again \(first on line 2\)",
        ),
        (b"1 PINHOLE 64 48 50 50 32\n", r"line 1: a PINHOLE camera has 4 parameters"),
        (b"1 PINHOLE 64 48 50 50 32 24\n\xff\n", r"byte 28 is not UTF-8"),
    ],
)
def test_bad_files_name_the_line_or_byte(tmp_path, data, message):
    path = tmp_path / "cameras"
    path.write_bytes(data)
    with pytest.raises(pf.FileFormatError, match=message):
        load_colmap_cameras(path)
    with pytest.raises(pf.FileFormatError, match=message):
        read_cameras(path)


def test_the_declared_count_is_checked_before_reading(tmp_path):
    # 10**12 cameras of at least 40 bytes would be 40 TB: refused from the first 8 bytes
    path = tmp_path / "cameras.bin"
    path.write_bytes(_binary((5, *PINHOLE), count=10**12))
    with pytest.raises(pf.FileFormatError, match=r"declares 1000000000000 cameras; its 64 "):
        load_colmap_cameras(path)


@pytest.mark.parametrize(
    ("kind", "where"), [("txt", r"line 5 \(camera 9\)"), ("bin", r"byte 64 \(camera 9\)")]
)
def test_a_camera_outside_its_domain_is_named_by_line_or_byte(tmp_path, kind, where):
    cameras = {
        5: ColmapCamera("PINHOLE", 64, 48, (50.0, 50.0, 32.0, 24.0)),
        9: ColmapCamera("PINHOLE", 64, 48, (-50.0, 50.0, 32.0, 24.0)),
    }
    path = tmp_path / f"cameras.{kind}"
    write_cameras(path, cameras)
    assert read_cameras(path) == cameras  # a COLMAP file all the same
    with pytest.raises(pf.FileFormatError, match=rf"{where}: fx must lie in \(0"):
        load_colmap_cameras(path)


def test_an_empty_file_holds_no_cameras(tmp_path):
    for name, data in (("cameras.txt", b"# no cameras\n"), ("cameras.bin", bytes(8))):
        (tmp_path / name).write_bytes(data)
        assert load_colmap_cameras(tmp_path / name) == ColmapCameras({})
    write_cameras(tmp_path / "out.bin", ColmapCameras({}))
    assert (tmp_path / "out.bin").read_bytes() == bytes(8)


def test_a_failed_write_leaves_the_old_file(tmp_path):
    path = tmp_path / "cameras.txt"
    write_cameras(path, {1: ColmapCamera("PINHOLE", 64, 48, (50.0, 50.0, 32.0, 24.0))})
    before = path.read_bytes()
    with pytest.raises(pf.InvalidInputError):
        write_cameras(path, {1: ColmapCamera("PINHOLE", 64, 48, (50.0, 50.0, 32.0, np.inf))})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["cameras.txt"]
