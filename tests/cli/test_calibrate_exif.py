"""``pfields calibrate IMAGE --checkpoint``: the EXIF focal length is a focal prior by default."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main
from pfields.io.exif import exif_focal_length

torch = pytest.importorskip("torch")
Image = pytest.importorskip("PIL.Image")

from pfields import torch as pft  # noqa: E402
from pfields.cli.calibrate import EXIF_PRIOR_SIGMA  # noqa: E402


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "binned.pth"
    pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=32).save_checkpoint(path)
    return path


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def exif_photo(path, focal_35mm=None, seed=0):
    """A rendered view saved by Pillow as a JPEG with a FocalLengthIn35mmFilm tag."""
    cam = pf.Pinhole.from_degrees(60, 40, vfov_deg=50, pitch_deg=5)
    view = pf.render(pf.synthetic_panorama(256, 128, seed=seed), cam, yaw=0.3).image
    image = Image.fromarray(np.ascontiguousarray(view))
    exif = image.getexif()
    if focal_35mm is not None:
        exif.get_ifd(0x8769)[0xA405] = focal_35mm
    image.save(path, exif=exif.tobytes(), quality=95)
    return path


def run(capsys, *args):
    status = main(["calibrate", *map(str, args), "--max-pixels", "200", "--json"])
    captured = capsys.readouterr()
    return status, [json.loads(line) for line in captured.out.splitlines()], captured.err


def test_the_exif_focal_is_a_prior_and_said(tmp_path, checkpoint, capsys):
    image = exif_photo(tmp_path / "photo.jpg", focal_35mm=40)
    status, (row,), err = run(capsys, image, "--checkpoint", checkpoint)
    assert status in (0, 1)
    focal = exif_focal_length(image).focal_px
    assert f"{image}: focal prior {focal:.1f} ± {EXIF_PRIOR_SIGMA * focal:.1f} px" in err
    assert "FocalLengthIn35mmFilm 40 mm" in err
    # the library call with that prior gives the same fit
    net = pft.PerspectiveNet.from_checkpoint(checkpoint)
    expected = pft.calibrate_image(
        image, checkpoint=net, max_pixels=200, priors={"focal": (focal, EXIF_PRIOR_SIGMA * focal)}
    )
    assert row["camera"] == pf.dict_from_camera(expected.camera)
    status, (free,), err = run(capsys, image, "--checkpoint", checkpoint, "--no-exif-prior")
    assert "EXIF" not in err
    plain = pft.calibrate_image(image, checkpoint=net, max_pixels=200)
    assert free["camera"] == pf.dict_from_camera(plain.camera)


def test_a_prior_on_the_focal_replaces_the_exif_one(tmp_path, checkpoint, capsys):
    image = exif_photo(tmp_path / "photo.jpg", focal_35mm=40)
    _, _, err = run(capsys, image, "--checkpoint", checkpoint, "--prior", "vfov_deg=50:5")
    assert "EXIF" not in err


def test_photos_of_one_focal_share_a_run_and_others_get_their_own(tmp_path, checkpoint, capsys):
    a = exif_photo(tmp_path / "a.jpg", focal_35mm=40, seed=1)
    b = exif_photo(tmp_path / "b.jpg", focal_35mm=40, seed=2)
    c = exif_photo(tmp_path / "c.jpg", focal_35mm=24, seed=3)
    d = exif_photo(tmp_path / "d.jpg", seed=4)  # no EXIF focal: no prior
    _, rows, err = run(capsys, a, b, c, d, "--checkpoint", checkpoint, "--quiet")
    assert [r["file"] for r in rows] == [str(p) for p in (a, b, c, d)]
    lines = [line for line in err.splitlines() if "focal prior" in line]
    assert len(lines) == 2
    assert lines[0].startswith(f"pfields calibrate: {a} and 1 more: focal prior")
    assert lines[1].startswith(f"pfields calibrate: {c}: focal prior")


def test_a_hostile_exif_block_is_one_warning_and_the_photo_is_calibrated(
    tmp_path, checkpoint, capsys
):
    image = exif_photo(tmp_path / "photo.jpg")
    data = image.read_bytes()
    block = b"II*\0" + struct.pack("<I", 8) + struct.pack("<H", 1)
    block += struct.pack("<HHI", 0x8769, 4, 1) + struct.pack("<I", 1 << 30) + b"\0" * 4
    segment = b"Exif\0\0" + block
    app1 = b"\xff\xe1" + struct.pack(">H", len(segment) + 2) + segment
    image.write_bytes(data[:2] + app1 + data[2:])
    status, rows, err = run(capsys, image, "--checkpoint", checkpoint)
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert warnings == [f"pfields calibrate: warning: {image}: EXIF ignored (EXIF directory "
                        "beyond the end of the block)"]  # fmt: skip
    assert status in (0, 1)
    assert len(rows) == 1
    assert "camera" in rows[0]


def test_sensor_width_needs_a_checkpoint(tmp_path, capsys):
    field = pf.save_field(
        tmp_path / "f.npz", pf.perspective_field(pf.Pinhole.from_degrees(8, 6, vfov_deg=50))
    )
    assert main(["calibrate", str(field), "--sensor-width-mm", "6"]) == 2
    assert "--sensor-width-mm needs --checkpoint" in capsys.readouterr().err
