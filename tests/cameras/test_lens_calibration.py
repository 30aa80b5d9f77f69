"""Calibration of the lens models from clean 240×180 fields (the generic plugin).

Every estimated parameter comes back: own parameters to 1e-6, the focal to 1e-6
relative, the principal point to 1e-4 px, roll and pitch to 1e-7 rad.
"""

from __future__ import annotations

import math

import pytest

import pfields as pf

W, H = 240, 180
POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 126.0, "cy": 84.5}
CASES = {
    "simple radial": (pf.BrownConrady.from_fov(W, H, 1.2, k1=-0.18, **POSE), ("k1",)),
    "radial": (pf.BrownConrady.from_fov(W, H, 1.2, k1=-0.2, k2=0.04, **POSE), ("k1", "k2")),
    "division": (pf.Division.from_fov(W, H, 1.6, k1=-0.25, **POSE), ("k1",)),
    "kannala_brandt k1": (pf.KannalaBrandt.from_fov(W, H, 2.4, k1=0.04, **POSE), ("k1",)),
    "eucm": (pf.EnhancedUnified.from_fov(W, H, 2.4, alpha=0.6, beta=1.15, **POSE), None),
    "fov": (pf.FieldOfView.from_fov(W, H, 2.2, omega=0.85, **POSE), None),
    "double_sphere": (pf.DoubleSphere.from_fov(W, H, 2.4, xi=-0.2, alpha=0.58, **POSE), None),
}


@pytest.mark.parametrize("name", list(CASES))
def test_clean_fields_give_the_camera_back(name):
    cam, estimate = CASES[name]
    result = pf.calibrate(pf.perspective_field(cam), model=cam.model, estimate=estimate)
    assert result.success, result.message
    got = result.camera
    assert type(got) is type(cam)
    for p in cam.parameters:
        if estimate is None and not p.estimated:
            continue
        assert getattr(got, p.name) == pytest.approx(getattr(cam, p.name), abs=1e-6), p.name
    assert got.fx == pytest.approx(cam.fx, rel=1e-6)
    assert got.cx == pytest.approx(cam.cx, abs=1e-4)
    assert got.cy == pytest.approx(cam.cy, abs=1e-4)
    assert got.roll == pytest.approx(cam.roll, abs=1e-7)
    assert got.pitch == pytest.approx(cam.pitch, abs=1e-7)
