"""``pfields calibrate --whiten``: the GLS fit of ``calibrate(..., whiten=True)``."""

import json

import numpy as np

import pfields as pf
from pfields.calibration import perturb_field
from pfields.cli import main


def test_whiten_is_the_gls_fit(tmp_path, capsys):
    cam = pf.Pinhole.from_degrees(96, 72, vfov_deg=60, roll_deg=-7, pitch_deg=11, cx=44.0)
    field = perturb_field(pf.perspective_field(cam), 4, sigma_px=3)
    path = pf.save_field(tmp_path / "smooth.npz", field)
    assert main(["calibrate", str(path), "--json", "--quiet", "--whiten"]) == 0
    white = json.loads(capsys.readouterr().out)
    assert main(["calibrate", str(path), "--json", "--quiet"]) == 0
    plain = json.loads(capsys.readouterr().out)
    gls = pf.calibrate(field, whiten=True)
    ls = pf.calibrate(field)
    assert "whitened" in white["message"]
    assert "whitened" not in plain["message"]
    assert np.isclose(white["values"]["roll_deg"], np.degrees(gls.camera.roll), atol=1e-6)
    assert np.isclose(plain["values"]["roll_deg"], np.degrees(ls.camera.roll), atol=1e-6)
    assert white["values"]["roll_deg"] != plain["values"]["roll_deg"]
