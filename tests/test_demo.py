import math
import subprocess
import sys

import numpy as np

import pfields as pf
from pfields.demo import run_demo
from pfields.testing import assertions


def test_demo_recovers_every_camera_and_writes_its_picture(tmp_path):
    lines: list[str] = []
    rows = run_demo(tmp_path, width=160, height=120, report=lines.append)
    assert (tmp_path / "demo.png").exists()
    assert (tmp_path / "panorama.png").exists()
    sheet = pf.read_image(tmp_path / "demo.png")
    assert sheet.ndim == 3
    assert sheet.shape[2] == 3
    assert {row.model for row in rows} == {"pinhole", "unified", "equirectangular"}
    for row in rows:
        assert row.success, row.name
        assert row.recovered is not None
        # Fields with 2° smooth noise and 5% outliers: a few degrees at most.
        roll = assertions.angle_difference(row.recovered.roll, row.true.roll)
        assert abs(math.degrees(float(roll))) < 3, row.name
        assert abs(math.degrees(row.recovered.pitch - row.true.pitch)) < 3, row.name
    assert any("recovered" in line for line in lines)
    assert lines[-1].startswith("wrote ")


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
