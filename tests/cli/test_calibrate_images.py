"""``pfields calibrate IMAGE --checkpoint FILE``: images through a network (random weights)."""

import json
import sys

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main

torch = pytest.importorskip("torch")

from pfields import torch as pft  # noqa: E402


def photo(path, seed=0, size=(56, 40)):
    cam = pf.Pinhole.from_degrees(*size, vfov_deg=60, pitch_deg=5)
    image = pf.render(pf.synthetic_panorama(256, 128, seed=seed), cam, yaw=0.3).image
    return pf.write_image(path, image)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Tiny random-weight networks saved as checkpoints: binned heads, and a ParamNet."""
    folder = tmp_path_factory.mktemp("checkpoints")
    torch.manual_seed(0)
    out = {}
    for version, name in (
        ("PersNet-360Cities", "binned.pth"),
        ("PersNet_Paramnet-GSV-centered", "paramnet.pth"),
    ):
        pft.PerspectiveNet.tiny(version, input_size=32).save_checkpoint(folder / name)
        out[version] = folder / name
    return out


@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_one_image_is_the_library_call(tmp_path, checkpoints, capsys):
    image = photo(tmp_path / "photo.jpg", seed=1)
    ckpt = checkpoints["PersNet_Paramnet-GSV-centered"]
    args = ["calibrate", str(image), "--checkpoint", str(ckpt), "--max-pixels", "256"]
    status = main([*args, "--loss", "linear"])
    out = capsys.readouterr().out
    net = pft.PerspectiveNet.from_checkpoint(ckpt)
    expected = pft.calibrate_image(image, checkpoint=net, loss="linear", max_pixels=256)
    assert status == (0 if expected.calibration.success else 1)
    assert out.startswith(f"{image}: pinhole fit {'ok' if status == 0 else 'FAILED'}")
    assert f"{np.degrees(expected.camera.roll):12.6f}" in out
    assert out.rstrip().endswith(
        "field predicted by PersNet_Paramnet-GSV-centered; ParamNet's camera started the fit"
    )


def test_a_folder_of_images_as_json_lines_with_field_files(tmp_path, checkpoints, capsys):
    folder = tmp_path / "photos"
    folder.mkdir()
    photo(folder / "a.jpg", seed=1)
    photo(folder / "b.PNG", seed=2)
    (folder / "notes.txt").write_text("not an image suffix: ignored")
    (folder / "c.png").write_bytes(b"not a png")
    ckpt = checkpoints["PersNet-360Cities"]
    fields = tmp_path / "fields"
    args = ["calibrate", str(folder), "--checkpoint", str(ckpt), "--json", "--max-pixels", "256"]
    status = main([*args, "--fields-dir", str(fields)])
    captured = capsys.readouterr()
    rows = [json.loads(line) for line in captured.out.splitlines()]
    assert [r["file"].rsplit("/", 1)[-1] for r in rows] == ["a.jpg", "b.PNG", "c.png"]
    assert status == 1  # c.png cannot be read
    assert "error" in rows[2]
    assert "c.png" in captured.err
    net = pft.PerspectiveNet.from_checkpoint(ckpt)
    for row, name in zip(rows[:2], ("a.jpg", "b.PNG"), strict=True):
        expected = pft.calibrate_image(folder / name, checkpoint=net, max_pixels=256)
        assert row["network"] == {"version": "PersNet-360Cities", "camera": None}
        assert row["values"]["roll_deg"] == np.degrees(expected.camera.roll)
        saved = pf.load_field(fields / f"{name.rsplit('.', 1)[0]}.npz")
        np.testing.assert_array_equal(saved.latitude, expected.field.latitude)
    assert sorted(p.name for p in fields.iterdir()) == ["a.npz", "b.npz"]


def test_images_without_a_checkpoint_and_bad_checkpoints_are_named(tmp_path, capsys):
    image = photo(tmp_path / "photo.jpg")
    assert main(["calibrate", str(image)]) == 2
    assert "photo.jpg: an image, not a field file: give --checkpoint FILE" in (
        capsys.readouterr().err
    )
    assert main(["calibrate", str(image), "--checkpoint", str(tmp_path / "none.pth")]) == 2
    assert "none.pth: No such file or directory" in capsys.readouterr().err
    assert main(["calibrate", str(image), "--checkpoint", str(image)]) == 2
    assert "photo.jpg is not a loadable torch checkpoint" in capsys.readouterr().err
    for extra, message in (
        (["--fields-dir", "x"], "--fields-dir needs --checkpoint FILE"),
        (["--net-version", "x"], "--net-version needs --checkpoint FILE"),
    ):
        assert main(["calibrate", str(image), *extra]) == 2
        assert message in capsys.readouterr().err


def test_options_that_do_not_apply_to_images_are_refused(tmp_path, checkpoints, capsys):
    image = photo(tmp_path / "photo.jpg")
    ckpt = str(checkpoints["PersNet-360Cities"])
    assert main(["calibrate", str(image), "--checkpoint", ckpt, "--workers", "2"]) == 2
    assert "--workers: images are calibrated in this process" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    photo(other / "photo.png")
    args = ["calibrate", str(image), str(other / "photo.png"), "--checkpoint", ckpt]
    assert main([*args, "--fields-dir", str(tmp_path / "f")]) == 2
    assert "several images would write the same field file: photo.npz" in (capsys.readouterr().err)
    args = ["calibrate", str(image), "--checkpoint", ckpt, "--net-version", "nope"]
    assert main(args) == 2
    assert "records version 'PersNet-360Cities'" in capsys.readouterr().err


def test_without_pytorch_the_error_says_what_to_install(tmp_path, monkeypatch, capsys):
    image = photo(tmp_path / "photo.jpg")
    for name in [m for m in sys.modules if m == "pfields.torch" or m.startswith("pfields.torch.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.delattr(pf, "torch", raising=False)
    monkeypatch.setitem(sys.modules, "torch", None)  # import torch → ImportError
    assert main(["calibrate", str(image), "--checkpoint", str(tmp_path / "x.pth")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pfields calibrate: error: --checkpoint: pfields.torch needs PyTorch")
    assert "pip install pfields[torch]" in err
