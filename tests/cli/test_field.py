import json

import numpy as np

import pfields as pf
from pfields.cli import main


def test_field_file_and_picture_from_parameters(tmp_path, capsys):
    out, picture = tmp_path / "f.npz", tmp_path / "f.png"
    argv = ["field", "--size", "40x30", "--vfov-deg", "70", "--pitch-deg", "12", "--roll-deg", "-5"]
    assert main([*argv, "--dtype", "float64", "--out", str(out), "--picture", str(picture)]) == 0
    expected = pf.Pinhole.from_degrees(40, 30, vfov_deg=70, pitch_deg=12, roll_deg=-5)
    assert pf.load_camera(out) == expected
    field = pf.load_field(out)
    np.testing.assert_array_equal(field.up, pf.perspective_field(expected).up)
    drawn = pf.viz.draw_field(None, field)
    expected = pf.viz.with_legend(drawn, pf.viz.latitude_legend(60))
    np.testing.assert_array_equal(pf.read_image(picture), expected)
    assert main([*argv, "--picture", str(picture), "--no-legend"]) == 0
    np.testing.assert_array_equal(pf.read_image(picture), drawn)
    text = capsys.readouterr().out
    assert "pinhole 40×30: roll -5°, pitch 12°, vfov 70°" in text
    assert f"wrote {out}" in text


def test_model_parameters_and_camera_files(tmp_path, capsys):
    argv = ["field", "--model", "unified", "--xi", "0.8", "--size", "32x32", "--vfov-deg", "150"]
    assert main([*argv, "--out", str(tmp_path / "u.npz")]) == 0
    camera = pf.load_camera(tmp_path / "u.npz")
    assert camera.model == "unified"
    assert camera.xi == 0.8
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(pf.dict_from_camera(camera)))
    assert main(["field", "--camera", str(path), "--out", str(tmp_path / "again.npz")]) == 0
    assert pf.load_camera(tmp_path / "again.npz") == camera
    assert main(["field", "--camera", str(tmp_path / "u.npz")]) == 0  # a field file's camera
    assert "unified 32×32" in capsys.readouterr().out


def test_bad_camera_options(tmp_path, capsys):
    assert main(["field", "--xi", "0.5"]) == 2
    assert "--xi is not a parameter of the pinhole model" in capsys.readouterr().err
    assert main(["field", "--vfov-deg", "190"]) == 2
    assert "vfov_deg must lie in" in capsys.readouterr().err
    assert main(["field", "--pitch-deg", "nan"]) == 2
    assert main(["field", "--out", str(tmp_path / "missing" / "f.npz")]) == 2
    assert "missing does not exist (nothing was written)" in capsys.readouterr().err
    assert main(["field", "--picture", str(tmp_path / "f.gif")]) == 2
    assert "cannot write images with suffix '.gif'" in capsys.readouterr().err
