"""Issue 25 item 5: ``calibrate_batch`` on NumPy — items equal ``calibrate``, failures per item.

The torch side (device, float32 fields, gradients) is ``tests/backends/test_calibrate_batch.py``.
Tolerances: clean fields are fitted exactly, so roll and pitch to 1e-8 rad (≈ 6e-7°, the
issue asks 1e-6°), focal and principal point to 1e-9 relative.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate_batch

SIZE = (64, 48)


def batch_of(cameras: list[pf.Camera]) -> pf.PerspectiveField:
    fields = [pf.perspective_field(c) for c in cameras]
    return pf.PerspectiveField(
        np.stack([f.up for f in fields]),
        np.stack([f.latitude for f in fields]),
        np.stack([f.valid for f in fields]),
    )


def lenses(model: str) -> list[pf.Camera]:
    w, h = SIZE
    common = {"roll": 0.08, "pitch": -0.2}
    if model == "pinhole":
        return [
            pf.Pinhole(w, h, 50.0, 50.0, 33.0, 23.5, **common),
            pf.Pinhole(w, h, 80.0, 80.0, 31.0, 25.0, roll=-0.3, pitch=0.4),
        ]
    if model == "unified":
        return [
            pf.UnifiedSpherical(w, h, 40.0, 40.0, 32.5, 24.0, xi=x, **common) for x in (0.3, 0.9)
        ]
    if model == "brown_conrady":
        return [pf.BrownConrady(w, h, 50.0, 50.0, 32.5, 24.0, k1=k, **common) for k in (-0.2, 0.1)]
    if model == "division":
        return [pf.Division(w, h, 40.0, 40.0, 32.5, 24.0, k1=k, **common) for k in (-0.2, 0.1)]
    assert model == "kannala_brandt"
    return [pf.KannalaBrandt(w, h, 30.0, 30.0, 32.5, 24.0, k1=k, **common) for k in (-0.02, 0.05)]


def assert_same_camera(got: pf.Camera, want: pf.Camera) -> None:
    for name in ("roll", "pitch"):
        assert abs(float(getattr(got, name)) - getattr(want, name)) <= 1e-8, name
    for name in ("fx", "fy", "cx", "cy"):
        assert float(getattr(got, name)) == pytest.approx(getattr(want, name), rel=1e-9), name
    for p in getattr(want, "parameters", ()):
        assert float(getattr(got, p.name)) == pytest.approx(getattr(want, p.name), abs=1e-8)


@pytest.mark.parametrize(
    "model", ["pinhole", "unified", "brown_conrady", "division", "kannala_brandt"]
)
def test_each_item_is_the_camera_and_equals_calibrate(model):
    cameras = lenses(model)
    out = calibrate_batch(batch_of(cameras), model)
    assert out.messages == ("converged",) * len(cameras)
    assert out.converged.all()
    assert (out.rms < 1e-9).all()
    for i, cam in enumerate(cameras):
        assert_same_camera(out.camera[i], cam)
        alone = pf.calibrate(pf.perspective_field(cam), model).camera
        assert_same_camera(out.camera[i], alone)


@pytest.mark.parametrize("model", ["pinhole", "brown_conrady"])
def test_from_a_distant_start_the_solver_itself_reaches_the_camera(model):
    cameras = lenses(model)
    start = pf.stack(
        [
            dataclasses.replace(
                c, roll=c.roll + 0.1, pitch=c.pitch - 0.08, fx=c.fx * 1.2, fy=c.fy * 1.2
            )
            for c in cameras
        ]
    )
    out = calibrate_batch(batch_of(cameras), model, initial=start)
    assert out.converged.all()
    assert (out.iterations >= 3).all()  # the start was far: Levenberg–Marquardt did the work
    for i, cam in enumerate(cameras):
        assert_same_camera(out.camera[i], cam)


def test_one_bad_item_never_fails_the_others():
    cameras = lenses("pinhole")
    fields = batch_of([*cameras, cameras[0]])
    blind = pf.PerspectiveField(
        fields.up,
        fields.latitude,
        np.concatenate([fields.valid[:2], np.zeros_like(fields.valid[2:])]),
    )
    out = calibrate_batch(blind, "pinhole")
    assert out.converged.tolist() == [True, True, False]
    assert out.messages[2] == "no valid pixel to fit"
    assert np.isnan(out.rms[2])
    for i, cam in enumerate(cameras):
        assert_same_camera(out.camera[i], cam)
    assert len(out) == 3


def test_held_parameters_stay_where_they_are():
    cameras = [dataclasses.replace(c, cx=32.0, cy=24.0) for c in lenses("pinhole")]
    out = calibrate_batch(batch_of(cameras), "pinhole", estimate_principal_point=False)
    assert np.asarray(out.camera.cx).tolist() == [32.0, 32.0]
    for i, cam in enumerate(cameras):
        assert_same_camera(out.camera[i], cam)


def test_bad_input_names_the_argument():
    field = pf.perspective_field(lenses("pinhole")[0])
    with pytest.raises(pf.InvalidInputError, match=r"batch of shape \(B, H, W\)"):
        calibrate_batch(field)
    fields = batch_of(lenses("pinhole"))
    with pytest.raises(pf.InvalidTypeError, match="PerspectiveField"):
        calibrate_batch(fields.up)
    with pytest.raises(pf.InvalidInputError, match="model must be one of"):
        calibrate_batch(fields, "nonesuch")
    with pytest.raises(pf.InvalidInputError, match="max_iterations"):
        calibrate_batch(fields, max_iterations=0)
    with pytest.raises(pf.InvalidInputError, match="up_weight"):
        calibrate_batch(fields, up_weight=2.0)
    with pytest.raises(pf.InvalidInputError, match="batch of 2 cameras"):
        calibrate_batch(fields, initial=pf.stack(lenses("pinhole")[:1]))
    with pytest.raises(pf.InvalidInputError, match="batch of pinhole cameras"):
        calibrate_batch(fields, initial=pf.stack(lenses("division")))
