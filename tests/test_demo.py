import math
import subprocess
import sys

import numpy as np

import pfields as pf
from pfields.demo import LENS_MODELS, demo_cameras, run_demo
from pfields.testing import assertions


def test_demo_recovers_every_camera_and_writes_its_picture(tmp_path):
    lines: list[str] = []
    rows = run_demo(tmp_path, width=160, height=120, report=lines.append)
    assert (tmp_path / "demo.png").exists()
    assert (tmp_path / "panorama.png").exists()
    sheet = pf.read_image(tmp_path / "demo.png")
    assert sheet.ndim == 3
    assert sheet.shape[2] == 3
    models = [pf.Pinhole, pf.UnifiedSpherical, pf.Equirectangular, pf.BrownConrady]
    assert {row.model for row in rows} == {m.model for m in [*models, pf.KannalaBrandt]}
    # four rows of four tiles: six views and their fields, two lenses undistorted and upright
    assert sheet.shape[0] > 4 * 120
    for row in rows:
        assert row.success, row.name
        assert row.recovered is not None
        # Fields with 2° smooth noise and 5% outliers: a few degrees at most.
        roll = assertions.angle_difference(row.recovered.roll, row.true.roll)
        assert abs(math.degrees(float(roll))) < 3, row.name
        assert abs(math.degrees(row.recovered.pitch - row.true.pitch)) < 3, row.name
    assert any("recovered" in line for line in lines)
    assert lines[-1].startswith("wrote ")


def test_the_demo_recovers_the_lens_distortion(tmp_path):
    rows = run_demo(tmp_path, width=160, height=120, report=lambda line: None)
    lenses = {row.model: row for row in rows if row.model in LENS_MODELS}
    assert set(lenses) == {pf.BrownConrady.model, pf.KannalaBrandt.model}
    for row in lenses.values():
        assert row.success, row.name
        assert type(row.recovered) is type(row.true)
        # the fitted coefficients (calibrate's default estimate set) near the true ones
        for p in row.true.parameters:
            if p.estimated:
                assert abs(getattr(row.recovered, p.name) - getattr(row.true, p.name)) < 0.03


def test_the_lens_views_are_undistorted_with_the_recovered_camera(tmp_path):
    # the contact sheet's two extra tiles per lens are the view reprojected from the
    # recovered camera to its undistorted pinhole and to that pinhole made upright
    from pfields.demo import _Pictures

    pano = pf.synthetic_panorama(512, 256, seed=0)
    pictures = _Pictures.start(tmp_path, pano)
    name, cam, yaw = next(c for c in demo_cameras(96, 64) if c[1].model == pf.BrownConrady.model)
    view = pictures.render(cam, yaw)
    pictures.add(name, view, pf.perspective_field(cam), cam)
    assert len(pictures.tiles) == 4
    flat = pf.undistorted(cam)
    expected = pf.reproject_maps(cam, pf.upright(flat)).apply(view).image
    np.testing.assert_array_equal(pictures.tiles[3], expected)


def test_demo_command_line(tmp_path):
    out = tmp_path / "demo"
    result = subprocess.run(
        [sys.executable, "-m", "pfields", "demo", "--out", str(out), "--size", "96x64"],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "true" in result.stdout
    assert (out / "demo.png").exists()
    image = pf.read_image(out / "demo.png")
    assert np.asarray(image).std() > 10  # not a blank picture


def test_demo_rejects_a_bad_size(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pfields", "demo", "--out", str(tmp_path), "--size", "big"],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert result.returncode == 2
    assert "size must be WIDTHxHEIGHT" in result.stderr
