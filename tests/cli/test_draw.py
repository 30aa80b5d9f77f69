import numpy as np

import pfields as pf
from pfields.cli import main

from .conftest import official_npz


def test_draw_is_draw_field(tmp_path, camera, field_file):
    image = pf.render(pf.synthetic_panorama(128, 64), camera).image
    image_file = pf.write_image(tmp_path / "img.png", image)
    out = tmp_path / "o.png"
    assert main(["draw", str(image_file), str(field_file), "--out", str(out)]) == 0
    expected = pf.viz.draw_field(image, pf.load_field(field_file))
    np.testing.assert_array_equal(pf.read_image(out), expected)
    argv = ["draw", str(image_file), str(field_file), "--out", str(out), "--spacing", "12"]
    assert main([*argv, "--alpha", "0", "--no-contours", "--no-horizon"]) == 0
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
