import json
import math

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main


@pytest.fixture
def fisheye():
    return pf.KannalaBrandt.from_degrees(48, 36, vfov_deg=140, roll_deg=9, pitch_deg=-12, k1=0.02)


@pytest.fixture
def fisheye_json(tmp_path, fisheye):
    path = tmp_path / "fisheye.json"
    path.write_text(json.dumps(pf.dict_from_camera(fisheye)))
    return path


@pytest.fixture
def photo(tmp_path, fisheye):
    view = pf.render(pf.synthetic_panorama(256, 128, seed=2), fisheye)
    return pf.write_image(tmp_path / "photo.png", view.image)


def test_to_pinhole_is_pf_reproject_to_undistorted(tmp_path, photo, fisheye, fisheye_json, capsys):
    out, mask, field = tmp_path / "flat.png", tmp_path / "mask.png", tmp_path / "flat.npz"
    argv = ["reproject", str(photo), "--camera", str(fisheye_json), "--to", "pinhole"]
    argv += ["--vfov-deg", "100", "--size", "40x30", "--out", str(out), "--mask", str(mask)]
    assert main([*argv, "--field", str(field), "--interpolation", "cubic"]) == 0
    target = pf.undistorted(fisheye, vfov=math.radians(100), width=40, height=30)
    expected = pf.reproject(pf.read_image(photo), fisheye, target, interpolation="cubic")
    np.testing.assert_array_equal(pf.read_image(out), expected.image)
    np.testing.assert_array_equal(pf.read_image(mask) == 255, expected.valid)
    assert pf.load_camera(field) == target
    text = capsys.readouterr().out
    assert text.startswith(f"{photo} (48×36): kannala_brandt 48×36: roll 9°, pitch -12°")
    assert "→ pinhole 40×30: roll 9°, pitch -12°, vfov 100°" in text
    assert f"{100 * expected.valid.mean():.1f}% of the output seen" in text


def test_to_upright_and_to_a_camera_file(tmp_path, photo, fisheye, fisheye_json, capsys):
    out = tmp_path / "straight.png"
    base = ["reproject", str(photo), "--camera", str(fisheye_json), "--out", str(out)]
    assert main([*base, "--to", "upright", "--fill", "7"]) == 0
    expected = pf.reproject(pf.read_image(photo), fisheye, pf.upright(fisheye), fill=7)
    np.testing.assert_array_equal(pf.read_image(out), expected.image)
    assert "→ kannala_brandt 48×36: roll 0°, pitch 0°" in capsys.readouterr().out
    # the source camera from a field file; the target from a camera JSON, levelled
    field_file = pf.save_field(tmp_path / "f.npz", pf.perspective_field(fisheye), camera=fisheye)
    pinhole = pf.Pinhole.from_degrees(32, 24, vfov_deg=90, roll_deg=3)
    target_json = tmp_path / "pinhole.json"
    target_json.write_text(json.dumps(pf.dict_from_camera(pinhole)))
    argv = ["reproject", str(photo), "--camera", str(field_file), "--out", str(out)]
    assert main([*argv, "--to", str(target_json), "--upright"]) == 0
    expected = pf.reproject(pf.read_image(photo), fisheye, pf.upright(pinhole))
    np.testing.assert_array_equal(pf.read_image(out), expected.image)


def test_errors(tmp_path, photo, fisheye_json, capsys):
    out = str(tmp_path / "o.png")
    base = ["reproject", str(photo), "--camera", str(fisheye_json), "--out", out]
    assert main([*base, "--to", "upright", "--vfov-deg", "90"]) == 2
    assert "--vfov-deg only go with --to pinhole" in capsys.readouterr().err
    assert main([*base, "--to", "upright", "--upright"]) == 2
    assert "--upright repeats --to upright" in capsys.readouterr().err
    assert main([*base, "--to", "pinhole", "--vfov-deg", "180"]) == 2
    assert "--vfov-deg must lie in (0, 180); got 180.0" in capsys.readouterr().err
    assert main([*base, "--to", str(tmp_path / "nothing.json")]) == 2
    assert "nothing.json: No such file" in capsys.readouterr().err
    assert main([*base, "--to", "pinhole", "--fill", "300"]) == 2
    assert "fill must be a whole number in [0, 255]" in capsys.readouterr().err
    small = pf.write_image(tmp_path / "small.png", np.zeros((10, 12, 3), np.uint8))
    assert (
        main(
            [
                "reproject",
                str(small),
                "--camera",
                str(fisheye_json),
                "--to",
                "pinhole",
                "--out",
                out,
            ]
        )
        == 2
    )
    assert "small.png is 12×10 but the camera of" in capsys.readouterr().err
    gif = str(tmp_path / "o.gif")
    assert (
        main(["reproject", "missing.png", "--camera", "x.json", "--to", "pinhole", "--out", gif])
        == 2
    )
    assert "cannot write images with suffix '.gif'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["reproject", str(photo), "--to", "pinhole", "--out", out])
    assert exit_info.value.code == 2
    assert "--camera" in capsys.readouterr().err
