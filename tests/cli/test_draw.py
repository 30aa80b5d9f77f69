import numpy as np

import pfields as pf
from pfields.cli import main

from .conftest import official_npz


def test_draw_is_draw_field_with_the_latitude_legend(tmp_path, camera, field_file):
    image = pf.render(pf.synthetic_panorama(128, 64), camera).image
    image_file = pf.write_image(tmp_path / "img.png", image)
    out = tmp_path / "o.png"
    assert main(["draw", str(image_file), str(field_file), "--out", str(out)]) == 0
    drawn = pf.viz.draw_field(image, pf.load_field(field_file))
    # a 32-pixel image: the legend is the shortest one, the picture centred beside it
    expected = pf.viz.with_legend(drawn, pf.viz.latitude_legend(60))
    np.testing.assert_array_equal(pf.read_image(out), expected)
    assert main(["draw", str(image_file), str(field_file), "--out", str(out), "--no-legend"]) == 0
    np.testing.assert_array_equal(pf.read_image(out), drawn)
    argv = ["draw", str(image_file), str(field_file), "--out", str(out), "--spacing", "12"]
    assert main([*argv, "--alpha", "0", "--no-contours", "--no-horizon", "--no-legend"]) == 0
    expected = pf.viz.draw_field(
        image,
        pf.load_field(field_file),
        spacing=12,
        overlay_alpha=0,
        contour_levels_deg=(),
        horizon=False,
    )
    np.testing.assert_array_equal(pf.read_image(out), expected)


def test_draw_reads_the_official_keys(tmp_path, camera):
    field = pf.perspective_field(camera)
    image_file = pf.write_image(tmp_path / "img.png", np.zeros((32, 48, 3), np.uint8))
    path = official_npz(tmp_path / "pred.npz", field)
    assert main(["draw", str(image_file), str(path), "--out", str(tmp_path / "o.png")]) == 0


def test_draw_refuses_a_field_of_another_size(tmp_path, field_file, capsys):
    image_file = pf.write_image(tmp_path / "img.png", np.zeros((10, 10), np.uint8))
    assert main(["draw", str(image_file), str(field_file), "--out", str(tmp_path / "o.png")]) == 2
    assert "is a field of shape (32, 48) but" in capsys.readouterr().err


def test_the_legend_is_as_tall_as_a_large_picture(tmp_path):
    camera = pf.Pinhole.from_degrees(300, 200, vfov_deg=60, pitch_deg=20)
    field_file = pf.save_field(tmp_path / "f.npz", pf.perspective_field(camera))
    image_file = pf.write_image(tmp_path / "img.png", np.full((200, 300, 3), 90, np.uint8))
    out = tmp_path / "o.png"
    assert main(["draw", str(image_file), str(field_file), "--out", str(out)]) == 0
    picture = pf.read_image(out)
    legend = pf.viz.latitude_legend(200)
    assert picture.shape == (200, 300 + 8 + legend.shape[1], 3)
    np.testing.assert_array_equal(picture[:, -legend.shape[1] :], legend)


def test_pictures_go_to_formats_that_hold_uint8_rgb(tmp_path, field_file, capsys):
    image_file = pf.write_image(tmp_path / "img.png", np.zeros((32, 48, 3), np.uint8))
    out = tmp_path / "o.exr"
    assert main(["draw", str(image_file), str(field_file), "--out", str(out)]) == 2
    assert "o.exr: a .exr image holds float16 or float32" in capsys.readouterr().err
    assert main(["field", "--size", "8x8", "--picture", str(tmp_path / "f.hdr")]) == 2
    captured = capsys.readouterr()
    assert "f.hdr: a .hdr image holds float32" in captured.err
    assert captured.out == ""  # refused before the work
