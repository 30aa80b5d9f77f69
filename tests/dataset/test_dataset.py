"""Tests of ``pfields dataset``: contents, determinism, resume, atomic writes, bad input."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields import dataset as ds
from pfields.cli import main
from pfields.dataset import decoded as ds_decoded
from pfields.dataset import job as ds_run
from pfields.dataset import views as ds_views
from pfields.runner import TMP_PREFIX, process_pool
from pfields.runner import storage as runner_storage
from pfields.testing import assert_fields_close

SIZE = "48x40"


@pytest.fixture(scope="module")
def panoramas(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("panoramas")
    for seed in (0, 1):
        pf.write_image(folder / f"scene{seed}.png", pf.synthetic_panorama(256, 128, seed=seed))
    return folder


@pytest.fixture
def messy(tmp_path, panoramas) -> Path:
    """Two good panoramas, an unreadable file, a non-2:1 image and a duplicate name."""
    folder = tmp_path / "messy"
    folder.mkdir()
    for p in panoramas.iterdir():
        (folder / p.name).write_bytes(p.read_bytes())
    (folder / "broken.png").write_bytes(b"this is not a png")
    pf.write_image(folder / "square.png", pf.synthetic_panorama(64, 64))
    pf.write_image(folder / "scene1.jpg", pf.synthetic_panorama(64, 32))
    (folder / "notes.txt").write_text("ignored: not an image suffix")
    return folder


def run_cli(src: Path, out: Path, *extra: str) -> int:
    args = [str(src), str(out), "--size", SIZE, "--views-per-panorama", "3", "--quiet", *extra]
    return main(["dataset", *args])


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file of a dataset by relative path (the lock file aside)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".pfields.lock"
    }


def manifest(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def test_writes_images_fields_and_manifest(tmp_path, panoramas):
    out = tmp_path / "out"
    assert run_cli(panoramas, out, "--seed", "5") == 0
    records = manifest(out)
    assert [r["name"] for r in records] == [f"scene{s}_{k:04d}" for s in (0, 1) for k in range(3)]
    for r in records:
        camera = pf.camera_from_dict(r["camera"])
        # The stored field is the exact field of the stored camera (float32 by default).
        assert pf.load_camera(out / r["field"]) == camera
        field = pf.load_field(out / r["field"])
        assert field.dtype == np.float32
        exact = pf.perspective_field(camera, dtype=np.float32)
        np.testing.assert_array_equal(field.up, exact.up)  # the round trip is bit-exact
        np.testing.assert_array_equal(field.latitude, exact.latitude)
        np.testing.assert_array_equal(field.valid, exact.valid)
        # The image is the render of the panorama (PNG is lossless).
        pano = pf.read_image(panoramas / r["panorama"])
        expected = pf.render(pano, camera, yaw=r["yaw"]).image
        np.testing.assert_array_equal(pf.read_image(out / r["image"]), expected)
        assert (camera.width, camera.height) == (48, 40) == (r["width"], r["height"])
        assert math.isclose(r["yaw_deg"], math.degrees(r["yaw"]))
        assert math.isclose(r["roll_deg"], math.degrees(camera.roll))
        assert math.isclose(r["pitch_deg"], math.degrees(camera.pitch))
        assert math.isclose(r["vfov_deg"], math.degrees(camera.vfov), rel_tol=1e-9)
        assert abs(r["roll_deg"]) <= 45
        assert 30 <= r["vfov_deg"] <= 120
        assert pf.load_metadata(out / r["field"])["user"]["view"] == r["view"]
    settings = json.loads((out / "dataset.json").read_text())
    assert settings["seed"] == 5
    assert settings["width"] == 48


CONFIG = ds.DatasetConfig(views_per_panorama=3, width=48, height=40)


def test_deterministic_byte_for_byte_whatever_the_workers(tmp_path, panoramas):
    one, two = tmp_path / "one", tmp_path / "two"
    assert run_cli(panoramas, one, "--workers", "1") == 0
    with process_pool(2, preload=("pfields.dataset.job",)) as pool:
        summary = ds.generate(CONFIG, panoramas, two, executor=pool, progress=False)
    assert summary.workers == 2
    assert summary.written == 6
    a, b = files_of(one), files_of(two)
    assert sorted(a) == sorted(b)
    assert len(a) == 2 * 3 * 2 + 3  # images, fields, manifest, settings, sources
    assert a == b
    other = tmp_path / "other"
    assert run_cli(panoramas, other, "--seed", "1") == 0
    assert files_of(other)["manifest.jsonl"] != a["manifest.jsonl"]


def test_cameras_depend_only_on_seed_name_and_index():
    config = ds.DatasetConfig(seed=3, width=48, height=40)
    a = ds.view_camera(config, "scene0", 2)
    assert a == ds.view_camera(config, "scene0", 2)
    assert a != ds.view_camera(config, "scene0", 1)
    assert a != ds.view_camera(config, "scene1", 2)
    assert a != ds.view_camera(ds.DatasetConfig(seed=4, width=48, height=40), "scene0", 2)
    tartan = ds.DatasetConfig(preset="tartanair", model="pinhole")
    camera, yaw = ds.view_camera(tartan, "x", 0)
    assert math.isclose(camera.vfov, math.radians(74))
    assert -math.pi <= yaw < math.pi


def test_adding_a_panorama_keeps_the_other_views(tmp_path, panoramas):
    first = tmp_path / "first"
    assert run_cli(panoramas, first) == 0
    bigger = tmp_path / "bigger"
    bigger.mkdir()
    for p in panoramas.iterdir():
        (bigger / p.name).write_bytes(p.read_bytes())
    pf.write_image(bigger / "alpha.png", pf.synthetic_panorama(256, 128, seed=9))
    second = tmp_path / "second"
    assert run_cli(bigger, second) == 0
    a, b = files_of(first), files_of(second)
    for name, content in a.items():
        if name.startswith(("images/", "fields/")):
            assert b[name] == content


def test_resume_skips_finished_views_and_completes_the_rest(tmp_path, panoramas, capsys):
    fresh, resumed = tmp_path / "fresh", tmp_path / "resumed"
    assert run_cli(panoramas, fresh) == 0
    assert run_cli(panoramas, resumed) == 0
    (resumed / "fields" / "scene1_0002.npz").unlink()  # unfinished: image but no field
    (resumed / "images" / "scene0_0001.png").unlink()
    (resumed / "fields" / "scene0_0001.npz").unlink()
    stale = resumed / "images" / f"{TMP_PREFIX}half.png"
    stale.write_bytes(b"half a file from a killed run")
    mtime = (resumed / "images" / "scene0_0000.png").stat().st_mtime_ns
    capsys.readouterr()
    assert run_cli(panoramas, resumed) == 0
    err = capsys.readouterr().err
    assert "2 views written, 4 already done, 0 failed" in err
    assert not stale.exists()
    assert (resumed / "images" / "scene0_0000.png").stat().st_mtime_ns == mtime  # untouched
    assert files_of(resumed) == files_of(fresh)


def test_resume_refuses_other_settings(tmp_path, panoramas, capsys):
    out = tmp_path / "out"
    assert run_cli(panoramas, out) == 0
    capsys.readouterr()
    assert run_cli(panoramas, out, "--seed", "8") == 2
    err = capsys.readouterr().err
    assert "other settings" in err
    assert "'seed': (0, 8)" in err


def test_writes_are_atomic(tmp_path, panoramas, monkeypatch):
    out = tmp_path / "out"
    replaced: list[Path] = []
    real_replace = os.replace

    def recording_replace(src, dst):
        replaced.append(Path(dst))
        real_replace(src, dst)

    monkeypatch.setattr(runner_storage.os, "replace", recording_replace)
    calls = {"n": 0}
    real_save = ds_run.save_field

    def crashing_save(path, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:  # the fourth field: write part of it, then die
            Path(path).write_bytes(b"PK\x03\x04 partial")
            raise KeyboardInterrupt
        return real_save(path, *args, **kwargs)

    monkeypatch.setattr(ds_run, "save_field", crashing_save)
    with pytest.raises(KeyboardInterrupt):
        ds.generate(CONFIG, panoramas, out, progress=False)
    # Every file under a final name arrived by os.replace from a temporary beside it.
    finals = [p for p in out.rglob("*") if p.is_file() and p.name != ".pfields.lock"]
    assert {p.resolve() for p in finals} <= {p.resolve() for p in replaced}
    assert not any(p.name.startswith(TMP_PREFIX) for p in finals)
    assert not (out / "fields" / "scene1_0000.npz").exists()
    assert len(list((out / "fields").iterdir())) == 3
    for p in (out / "fields").iterdir():
        pf.load_field(p)  # complete files only
    monkeypatch.setattr(ds_run, "save_field", real_save)
    fresh = tmp_path / "fresh"
    assert run_cli(panoramas, fresh) == 0
    assert run_cli(panoramas, out) == 0
    assert files_of(out) == files_of(fresh)


def test_bad_panoramas_are_reported_by_name_and_skipped(tmp_path, messy, panoramas, capsys):
    out = tmp_path / "out"
    assert run_cli(messy, out, "--workers", "2") == 1
    err = capsys.readouterr().err
    assert "skipped broken.png: not a readable image" in err
    assert "skipped square.png: not a 2:1 equirectangular panorama (got 64×64 pixels)" in err
    assert "skipped scene1.png: same name as scene1.jpg" in err
    assert "ignored 1 file(s) that are not panoramas: notes.txt" in err
    assert "2 of 5 panoramas, 6 views written, 0 already done, 3 failed" in err
    failed = [json.loads(line) for line in (out / "failed.jsonl").read_text().splitlines()]
    assert [f["panorama"] for f in failed] == ["broken.png", "square.png"]  # not duplicates
    names = {r["panorama"] for r in manifest(out)}
    assert names == {"scene0.png", "scene1.jpg"}
    assert sorted(p.name for p in (out / "images").iterdir()) == [
        f"scene{s}_{k:04d}.png" for s in (0, 1) for k in range(3)
    ]


def test_make_view_is_render_plus_field():
    pano = pf.synthetic_panorama(128, 64)
    cam = pf.UnifiedSpherical(40, 30, 10.0, 10.0, 20.0, 15.0, 1.5, roll=0.1)
    image, field = ds.make_view(pano, cam, 0.4, field_dtype="float64")
    np.testing.assert_array_equal(image, pf.render(pano, cam, yaw=0.4).image)
    assert_fields_close(field, pf.perspective_field(cam), up_atol=0.0, latitude_atol=0.0)
    # ξ = 1.5: a disc of radius 10/√1.25 ≈ 8.9 px; outside it the image is 0 and the
    # field invalid, at the same pixels.
    assert 0 < field.valid.sum() < field.valid.size
    view = pf.render(pano, cam, yaw=0.4)
    np.testing.assert_array_equal(field.valid, view.valid)
    assert (image[~view.valid] == 0).all()
    disc = pf.UnifiedSpherical(8, 8, 1.0, 1.0, 4.0, 4.0, 2.0)  # the disc misses the edges
    record = ds.view_record(ds.DatasetConfig(), "p.png", 0, disc, 0.0)
    assert math.isnan(record["vfov_deg"])


@pytest.mark.parametrize(
    "extra", [("--size", "48"), ("--size", "0x4"), ("--model", "fisheye"), ("--preset", "nyu")]
)
def test_bad_arguments_exit_with_usage(tmp_path, panoramas, extra):
    with pytest.raises(SystemExit) as info:
        run_cli(panoramas, tmp_path / "out", *extra)
    assert info.value.code == 2


def test_bad_numbers_and_folders(tmp_path, panoramas, capsys):
    assert run_cli(panoramas, tmp_path / "a", "--views-per-panorama", "0") == 2
    assert run_cli(panoramas, tmp_path / "b", "--seed", "-1") == 2
    assert run_cli(panoramas, tmp_path / "b", "--workers", "-1") == 2
    assert run_cli(tmp_path / "missing", tmp_path / "c") == 2
    assert "is not a folder (missing)" in capsys.readouterr().err


def test_progress_bar_goes_to_stderr(tmp_path, panoramas, capsys):
    assert main(["dataset", str(panoramas), str(tmp_path / "o"), "--size", SIZE,
                 "--views-per-panorama", "2"]) == 0  # fmt: skip
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "4/4 views" in captured.err


def test_fisheye_views_and_16_bit_panoramas(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    deep = (pf.synthetic_panorama(256, 128, seed=3).astype(np.uint16) * 257)[..., 0]
    pf.write_image(src / "grey16.png", deep)
    out = tmp_path / "out"
    assert run_cli(src, out, "--model", "unified", "--interpolation", "nearest") == 0
    for r in manifest(out):
        camera = pf.camera_from_dict(r["camera"])
        assert camera.model == "unified"
        image = pf.read_image(out / r["image"])
        assert image.dtype == np.uint16
        assert image.shape == (40, 48)
        expected = pf.render(deep, camera, yaw=r["yaw"], interpolation="nearest")
        np.testing.assert_array_equal(image, expected.image)
        assert pf.load_field(out / r["field"]).shape == (40, 48)


def test_a_panorama_that_cannot_be_rendered_is_reported(tmp_path, panoramas, monkeypatch, capsys):
    real = ds_views.make_view

    def picky(panorama, camera, yaw, **kwargs):
        if np.array_equal(panorama, refused):
            raise pf.InvalidInputError("panorama width must lie in [2, 32763] pixels")
        return real(panorama, camera, yaw, **kwargs)

    refused = pf.read_image(panoramas / "scene1.png")
    monkeypatch.setattr(ds_run, "make_view", picky)
    out = tmp_path / "out"
    assert run_cli(panoramas, out) == 1
    err = capsys.readouterr().err
    assert "skipped scene1.png: cannot render view 0 (panorama width must lie in" in err
    assert [r["panorama"] for r in manifest(out)] == ["scene0.png"] * 3


def test_a_machines_workers_share_a_panoramas_decoded_pixels(tmp_path, monkeypatch):
    path = tmp_path / "p.png"
    pf.write_image(path, pf.synthetic_panorama(64, 32, seed=3))
    pano = ds.sources.discover(tmp_path)[0][0]
    sha = ds.sources.fingerprint(pano.url)["sha256"]
    cache = tmp_path / "cache"
    cache.mkdir()
    reads = []
    real = ds_decoded.read_panorama
    monkeypatch.setattr(ds_decoded, "read_panorama", lambda p: reads.append(p) or real(p))
    first = ds_decoded.decoded(pano.url, str(cache), sha)  # decoded, and the raw copy made
    again = ds_decoded.decoded(pano.url, str(cache), sha)  # another worker: mapped
    assert len(reads) == 1
    assert isinstance(again, np.memmap)
    assert not again.flags.writeable
    np.testing.assert_array_equal(again, first)
    assert again.dtype == first.dtype == np.uint8
    ds_decoded.drop(str(cache), sha)  # its tasks are back: the copy goes
    assert list(cache.iterdir()) == []
    ds_decoded.decoded(pano.url, str(cache), sha)
    ds_decoded.decoded(pano.url, None, sha)  # no folder: decoded
    elsewhere = tmp_path / "on-the-callers-machine"  # a worker of another machine
    np.testing.assert_array_equal(ds_decoded.decoded(pano.url, str(elsewhere), sha), first)
    assert len(reads) == 4
    assert not elsewhere.exists()  # decoded for itself, nothing made


@pytest.mark.skipif(os.name != "posix", reason="the sweep is POSIX only")
def test_a_killed_runs_shared_folder_is_removed_by_the_next_run(tmp_path, monkeypatch):
    import subprocess
    import sys

    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    dead = tmp_path / f"{ds_decoded.PREFIX}{int(gone.stdout)}-abc"
    live = tmp_path / f"{ds_decoded.PREFIX}{os.getpid()}-def"
    other = tmp_path / "pfields-panoramas-notapid-x"
    for folder in (dead, live, other):
        folder.mkdir()
        (folder / "x.npy").write_bytes(b"0")
    assert ds_decoded.sweep_stale(str(tmp_path)) == 1
    assert not dead.exists()
    assert live.exists()
    assert other.exists()
    monkeypatch.setattr(ds_decoded.tempfile, "tempdir", str(tmp_path))
    made = ds_decoded.shared_folder()  # a new run sweeps first, then names its own
    assert Path(made).name.startswith(f"{ds_decoded.PREFIX}{os.getpid()}-")
    assert oct(os.stat(made).st_mode & 0o777) == oct(0o700)
