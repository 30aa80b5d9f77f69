"""Dataset storage and inputs: compact/none fields, HDR/EXR, recursion, failures, extension,
URLs, reading back, bounded work, bad sizes and folders."""

from __future__ import annotations

import json
import math
import os
import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings

import pfields as pf
from pfields import dataset as ds
from pfields.cli import main
from pfields.dataset import job as ds_job
from pfields.dataset import media
from pfields.runner import Store
from pfields.testing import cameras

CONFIG = ds.DatasetConfig(views_per_panorama=2, width=40, height=32)


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("src")
    for seed in (0, 1):
        pf.write_image(folder / f"scene{seed}.png", pf.synthetic_panorama(128, 64, seed=seed))
    return folder


def files_of(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".pfields.lock"
    }


# -- compact fields ----------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(camera=cameras(max_size=24))
def test_compact_fields_are_within_the_stated_precision(camera):
    exact = pf.perspective_field(camera)  # float64
    decoded = ds.decode_compact(ds.encode_compact(exact), "float64")
    np.testing.assert_array_equal(decoded.valid, exact.valid)
    if exact.valid.any():
        up = np.degrees(pf.up_error(decoded, exact))[exact.valid]
        lat = np.degrees(pf.latitude_error(decoded, exact))[exact.valid]
        assert up.max() <= ds.COMPACT_UP_ERROR_DEG * (1 + 1e-9)
        assert lat.max() <= ds.COMPACT_LATITUDE_ERROR_DEG * (1 + 1e-9)


def test_compact_precision_is_reached_and_float32_adds_its_rounding():
    camera = pf.UnifiedSpherical.from_fov(96, 64, 2.6, xi=1.1, roll=0.3, pitch=-0.4)
    exact = pf.perspective_field(camera)
    decoded = ds.decode_compact(ds.encode_compact(exact.astype(np.float32)), "float32")
    up = np.degrees(pf.up_error(decoded.astype(np.float64), exact))[exact.valid]
    lat = np.degrees(pf.latitude_error(decoded.astype(np.float64), exact))[exact.valid]
    # the bound is tight: half a step is nearly reached somewhere on 6k pixels
    assert 0.9 * ds.COMPACT_UP_ERROR_DEG < up.max() <= ds.COMPACT_UP_ERROR_DEG + 2e-5
    assert 0.9 * ds.COMPACT_LATITUDE_ERROR_DEG < lat.max() <= ds.COMPACT_LATITUDE_ERROR_DEG + 2e-5
    assert math.isclose(ds.COMPACT_UP_ERROR_DEG, 0.00275, rel_tol=2e-3)
    assert math.isclose(ds.COMPACT_LATITUDE_ERROR_DEG, 0.00137, rel_tol=3e-3)


def test_malformed_compact_fields_are_refused():
    good = ds.encode_compact(pf.perspective_field(pf.Pinhole.from_degrees(4, 4, vfov_deg=50)))
    with pytest.raises(pf.FileFormatError, match="16-bit RGB"):
        ds.decode_compact(good.astype(np.uint8))
    bad = good.copy()
    bad[0, 0, 2] = 7
    with pytest.raises(pf.FileFormatError, match="validity channel"):
        ds.decode_compact(bad)


@pytest.mark.parametrize("fields", ["compact", "none"])
def test_field_storage_reads_back_as_the_exact_field(tmp_path, source, fields):
    exact_out = tmp_path / "npz"
    ds.generate(CONFIG, source, exact_out, progress=False)
    config = ds.DatasetConfig(views_per_panorama=2, width=40, height=32, fields=fields)
    out = tmp_path / fields
    summary = ds.generate(config, source, out, progress=False)
    assert summary.written == 4
    exact, other = ds.open(exact_out), ds.open(out)
    assert len(other) == len(exact) == 4
    for a, b in zip(exact, other, strict=True):
        assert a.camera == b.camera
        np.testing.assert_array_equal(a.image, b.image)
        if fields == "none":  # recomputed from the manifest's camera: bit-exact
            assert b.record["field"] is None
            np.testing.assert_array_equal(a.field.up, b.field.up)
            np.testing.assert_array_equal(a.field.latitude, b.field.latitude)
        else:
            assert b.record["field"].endswith(".png")
            up = np.degrees(pf.up_error(a.field, b.field))[a.field.valid]
            assert up.max() <= ds.COMPACT_UP_ERROR_DEG + 1e-5
    stored = {p.parent.name for p in out.rglob("*.*") if p.parent != out}
    assert stored == ({"images"} if fields == "none" else {"images", "fields"})


# -- inputs ------------------------------------------------------------------------------------


def test_hdr_and_exr_panoramas_give_png_or_exr_views(tmp_path):
    pytest.importorskip("OpenEXR")
    src = tmp_path / "src"
    src.mkdir()
    radiance = pf.synthetic_panorama(128, 64, seed=2).astype(np.float32) / 255 * 3  # > 1 too
    assert cv2.imwrite(str(src / "sky.hdr"), radiance[..., ::-1])
    pf.write_image(src / "room.exr", radiance)
    for image_format in ("png", "exr"):
        config = ds.DatasetConfig(views_per_panorama=2, width=40, height=32,
                                  image_format=image_format)  # fmt: skip
        out = tmp_path / image_format
        assert ds.generate(config, src, out, progress=False).written == 4
        for view in ds.open(out):
            pano = media.read_panorama(src / view.record["panorama"])
            assert pano.dtype == np.float32
            rendered = pf.render(pano, view.camera, yaw=view.yaw).image
            if image_format == "png":
                assert view.image.dtype == np.uint16
                np.testing.assert_array_equal(view.image, media.png_view(rendered))
                assert view.image.max() == 65535  # radiance above 1 is clipped
            else:
                assert view.image.dtype == np.float32
                np.testing.assert_array_equal(view.image, rendered)
    np.testing.assert_array_equal(pf.read_image(src / "room.exr"), radiance)  # exact


def test_recursive_discovery_keeps_relative_names(tmp_path):
    src = tmp_path / "src"
    for area in ("area_1", "area_2"):
        (src / area).mkdir(parents=True)
        pf.write_image(src / area / "pano.png", pf.synthetic_panorama(64, 32, seed=len(area)))
    (src / ".hidden").mkdir()
    pf.write_image(src / ".hidden" / "x.png", pf.synthetic_panorama(64, 32))
    (src / "readme.txt").write_text("not a panorama")
    flat = ds.generate(CONFIG, src, tmp_path / "flat", progress=False)
    assert (flat.panoramas, flat.ignored) == (0, ["readme.txt"])
    deep = ds.generate(CONFIG, src, tmp_path / "deep", recursive=True, progress=False)
    assert deep.panoramas == 2
    names = [v.name for v in ds.open(tmp_path / "deep")]
    assert names == ["area_1/pano_0000", "area_1/pano_0001", "area_2/pano_0000", "area_2/pano_0001"]
    assert (tmp_path / "deep" / "images" / "area_2" / "pano_0001.png").is_file()
    # the cameras are those of the relative name
    view = ds.open(tmp_path / "deep")[2]
    assert (view.camera, view.yaw) == ds.view_camera(CONFIG, "area_2/pano", 0)


def test_failed_panoramas_are_recorded_skipped_then_retried(tmp_path, source, capsys):
    src = tmp_path / "src"
    src.mkdir()
    for p in source.iterdir():
        (src / p.name).write_bytes(p.read_bytes())
    (src / "broken.jpg").write_bytes(b"not a jpeg")
    out = tmp_path / "out"
    args = [str(src), str(out), "--size", "40x32", "--views-per-panorama", "2", "--quiet"]
    assert main(["dataset", *args]) == 1
    assert "skipped broken.jpg: not a readable image" in capsys.readouterr().err
    failed = [json.loads(line) for line in (out / "failed.jsonl").read_text().splitlines()]
    assert [f["panorama"] for f in failed] == ["broken.jpg"]
    reason = failed[0]["reason"]
    assert reason.startswith("not a readable image")
    # a resume does not try it again, and says so
    summary = ds.generate(CONFIG, src, out, progress=False)
    assert summary.failed == {"broken.jpg": reason}
    assert summary.written == 0
    # repaired and retried: it is used, and failed.jsonl goes away
    pf.write_image(src / "broken.jpg", pf.synthetic_panorama(128, 64, seed=5))
    assert ds.generate(CONFIG, src, out, progress=False).failed == {"broken.jpg": reason}
    summary = ds.generate(CONFIG, src, out, retry_failed=True, progress=False)
    assert (summary.failed, summary.written, summary.skipped) == ({}, 2, 4)
    assert not (out / "failed.jsonl").exists()
    assert [v.record["panorama"] for v in ds.open(out)][:2] == ["broken.jpg"] * 2


def test_more_views_extend_a_dataset_fewer_are_refused(tmp_path, source):
    small, big = tmp_path / "small", tmp_path / "big"
    ds.generate(CONFIG, source, small, progress=False)
    four = ds.DatasetConfig(views_per_panorama=4, width=40, height=32)
    summary = ds.generate(four, source, small, progress=False)
    assert (summary.written, summary.skipped) == (4, 4)
    ds.generate(four, source, big, progress=False)
    assert files_of(small) == files_of(big)
    with pytest.raises(pf.PFieldsError, match="holds 4 views per panorama; ask for 4 or more"):
        ds.generate(CONFIG, source, small, progress=False)


def test_fsspec_memory_store_holds_the_same_files(tmp_path, source):
    fsspec = pytest.importorskip("fsspec")
    local = tmp_path / "local"
    ds.generate(CONFIG, source, local, progress=False)
    url = "memory://pfields-test/set"
    try:
        summary = ds.generate(CONFIG, source, url, progress=False)
        assert summary.written == 4
        fs = fsspec.filesystem("memory")
        remote = {p.split("/set/", 1)[1]: fs.cat_file(p) for p in fs.find("/pfields-test/set")}
        assert remote == files_of(local)
        views = ds.open(url)
        np.testing.assert_array_equal(views[3].image, ds.open(local)[3].image)
        assert views[3].field.shape == (32, 40)
        # a resume on the store finds the finished views
        assert ds.generate(CONFIG, source, url, progress=False).skipped == 4
        # panoramas can come from a URL as well
        for p in source.iterdir():
            fs.pipe_file(f"/pfields-test/src/{p.name}", p.read_bytes())
        again = tmp_path / "from-url"
        ds.generate(CONFIG, "memory://pfields-test/src", again, progress=False)
        assert files_of(again) == files_of(local)
    finally:
        fsspec.filesystem("memory").rm("/pfields-test", recursive=True)


def test_a_huge_view_count_starts_work_at_once(tmp_path, source, monkeypatch):
    """10**9 views per panorama: the first view is rendered before any other is planned."""
    planned = {"cameras": 0}
    real = ds_job.view_camera

    def counting(*args):
        planned["cameras"] += 1
        return real(*args)

    def first_task(task):
        raise KeyboardInterrupt(f"{planned['cameras']} cameras drawn, {len(task.indices)} views")

    monkeypatch.setattr(ds_job, "view_camera", counting)
    monkeypatch.setattr(ds_job, "_render", first_task)
    config = ds.DatasetConfig(views_per_panorama=10**9, width=40, height=32)
    with pytest.raises(KeyboardInterrupt, match="0 cameras drawn, 64 views"):
        ds.generate(config, source, tmp_path / "out", progress=False)


def test_reader_sequence_protocol(tmp_path, source):
    out = tmp_path / "out"
    ds.generate(CONFIG, source, out, progress=False)
    views = ds.open(out)
    assert [v.name for v in views[1:3]] == ["scene0_0001", "scene1_0000"]
    assert views[-1].name == "scene1_0001"
    with pytest.raises(IndexError):
        views[4]
    with pytest.raises(pf.PFieldsError, match=r"no manifest\.jsonl"):
        ds.open(tmp_path)
    again = pickle.loads(pickle.dumps(views))
    assert again[2].name == "scene1_0000"
    assert again[2].camera == views[2].camera
    manifest = out / "manifest.jsonl"
    manifest.write_bytes(manifest.read_bytes().rstrip(b"\n"))  # edited by hand
    assert ds.open(out)[-1].name == "scene1_0001"
    manifest.write_text("not json\n")
    with pytest.raises(pf.FileFormatError, match="line 1 is not JSON"):
        ds.open(out)[0]


# -- bad sizes, folders, modes ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("size", "message"),
    [
        ("40000x4", "width must be a whole number of pixels in [1, 32766]"),
        ("6000x6000", "at most 33554432 pixels"),
    ],
)
def test_sizes_opencv_or_memory_cannot_take_are_refused(tmp_path, source, capsys, size, message):
    assert main(["dataset", str(source), str(tmp_path / "o"), "--size", size]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1
    assert "Traceback" not in err
    with pytest.raises(pf.InvalidInputError, match="an int"):
        ds.DatasetConfig(width=True)


def test_output_onto_a_file_or_unwritable_is_one_line(tmp_path, source, capsys, monkeypatch):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["dataset", str(source), str(target), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"pfields dataset: error: output {target} is a file, not a folder\n"

    def refuse(self, prefix=""):
        raise PermissionError(13, "Permission denied", str(self.path))

    monkeypatch.setattr(Store, "makedirs", refuse)
    assert main(["dataset", str(source), str(tmp_path / "ro"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"pfields dataset: error: {tmp_path / 'ro'}: Permission denied\n"


def test_a_folder_in_use_is_refused(tmp_path, source, capsys):
    out = tmp_path / "out"
    out.mkdir()
    with Store(out).lock():
        assert main(["dataset", str(source), str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"is in use by another pfields run (pid {os.getpid()}" in err
    assert main(["dataset", str(source), str(out), "--quiet", "--size", "40x32"]) == 0


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_files_get_the_umask_mode(tmp_path, source, umask):
    previous = os.umask(umask)
    try:
        out = tmp_path / "out"
        ds.generate(CONFIG, source, out, progress=False)
    finally:
        os.umask(previous)
    for path in out.rglob("*"):
        mode = path.stat().st_mode & 0o777
        assert mode == (0o777 if path.is_dir() else 0o666) & ~umask, path


def test_bad_arguments_of_the_public_pieces_are_named(tmp_path):
    store = Store(tmp_path)
    record = {
        "name": "p_0000",
        "camera": pf.dict_from_camera(pf.Pinhole.from_degrees(8, 6, vfov_deg=60)),
    }
    assert ds.ViewRecord(store, record, "float64").field.up.dtype == np.float64
    with pytest.raises(pf.InvalidTypeError, match="store must be"):
        ds.ViewRecord(str(tmp_path), record, "float32")
    with pytest.raises(pf.InvalidInputError, match="record must be"):
        ds.ViewRecord(store, {"name": "p_0000"}, "float32")
    with pytest.raises(pf.InvalidInputError, match="field_dtype must be one of"):
        ds.ViewRecord(store, record, "float16")
    with pytest.raises(pf.InvalidTypeError, match="panoramas must be"):
        ds.discover(math.nan)
    with pytest.raises(pf.InvalidTypeError, match="panoramas must be a sequence; got bytes"):
        ds.discover(b"folder")
    with pytest.raises(pf.InvalidInputError, match="panoramas must be a non-empty path"):
        ds.discover("")
    with pytest.raises(pf.InvalidTypeError, match="field must be a PerspectiveField"):
        ds.encode_compact(math.nan)
    with pytest.raises(pf.InvalidInputError, match="model must be one of"):
        ds.DatasetConfig(1, 8, 6, np.array([]))
    config = ds.DatasetConfig(views_per_panorama=1, width=8, height=6)
    camera = pf.Pinhole.from_degrees(8, 6, vfov_deg=60)
    with pytest.raises(pf.InvalidInputError, match="panorama_file must name a file"):
        ds.view_record(config, "", 0, camera, 0.0)
