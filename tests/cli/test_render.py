import math

import numpy as np
import pytest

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


def test_views_wider_than_opencvs_remap_limit_are_one_line(tmp_path, panorama_file, capsys):
    # cv2.remap refuses a side ≥ 2¹⁵ − 1 (this was status 3): pfields.limits.MAX_SIZE
    out = tmp_path / "wide.png"
    argv = ["render", str(panorama_file), "--out", str(out), "--size", "40000x4"]
    assert main([*argv, "--vfov-deg", "10"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "pfields render: error: width must be a whole number of pixels in [1, 32766]; got 40000\n"
    )
    assert not out.exists()


def test_sizes_beyond_what_pfields_reads_back_are_refused(tmp_path, panorama_file, capsys):
    for command in (["field"], ["render", str(panorama_file), "--out", str(tmp_path / "v.png")]):
        with pytest.raises(SystemExit) as exit_info:
            main([*command, "--size", "16384x16385"])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert "size must be at most 268435456 pixels" in err
        assert "got 16384x16385 = 268451840 pixels" in err


def test_an_output_format_that_cannot_hold_the_view_is_refused_before_the_work(
    tmp_path, panorama_file, capsys
):
    out = tmp_path / "v.hdr"  # float32 only; the panorama is uint8
    assert main(["render", str(panorama_file), "--out", str(out), "--size", "8x8"]) == 2
    err = capsys.readouterr().err
    assert "v.hdr: a .hdr image holds float32 with 3 channel(s); this one would be uint8" in err
    assert err.rstrip().endswith("use .png, .jpg, .jpeg, .tif, .tiff, .webp, .bmp")
    assert not out.exists()
