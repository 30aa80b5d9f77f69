import math

import numpy as np

import pfields as pf
from pfields.cli import main


def test_render_is_pf_render(tmp_path, panorama_file, capsys):
    out, field_out = tmp_path / "v.png", tmp_path / "v.npz"
    argv = ["render", str(panorama_file), "--out", str(out), "--field", str(field_out)]
    argv += ["--size", "48x36", "--vfov-deg", "80", "--yaw-deg", "30", "--pitch-deg", "-20"]
    assert main([*argv, "--interpolation", "cubic"]) == 0
    camera = pf.Pinhole.from_degrees(48, 36, vfov_deg=80, pitch_deg=-20)
    expected = pf.render(
        pf.read_image(panorama_file), camera, yaw=math.radians(30), interpolation="cubic"
    )
    np.testing.assert_array_equal(pf.read_image(out), expected.image)
    assert pf.load_camera(field_out) == camera
    np.testing.assert_array_equal(pf.load_field(field_out).up, pf.perspective_field(camera).up)
    assert pf.load_metadata(field_out)["user"]["yaw"] == math.radians(30)
    assert "at yaw 30°" in capsys.readouterr().out


def test_render_other_models_and_errors(tmp_path, panorama_file, capsys):
    out = tmp_path / "fish.png"
    argv = ["render", str(panorama_file), "--out", str(out), "--model", "unified", "--xi", "1"]
    assert main([*argv, "--size", "40x40", "--vfov-deg", "170"]) == 0
    assert pf.read_image(out).shape == (40, 40, 3)
    assert main(["render", str(tmp_path / "none.png"), "--out", str(out)]) == 2
    assert "none.png: No such file" in capsys.readouterr().err
    assert main(["render", str(panorama_file), "--out", str(out), "--yaw-deg", "inf"]) == 2
    assert "--yaw-deg must be finite" in capsys.readouterr().err


def test_the_output_suffix_is_checked_before_the_work(tmp_path, capsys):
    assert main(["render", str(tmp_path / "missing.png"), "--out", str(tmp_path / "v.gif")]) == 2
    assert "cannot write images with suffix '.gif'" in capsys.readouterr().err
