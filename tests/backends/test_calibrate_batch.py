"""Issue 25 item 5: ``pfields.torch.calibrate`` — batched on torch, equal to NumPy, differentiable.

- every item of a torch batch equals the NumPy ``calibrate`` of its field (roll and pitch
  to 1e-8 rad ≈ 6e-7°; focal, principal point and own parameters to 1e-9 relative);
- float32 fields are fitted in float64 on their device;
- the cameras' parameters are differentiable in the fields: ``gradcheck`` (fast mode, random
  directions) on small fields, and the gradient of the focal in the latitudes equals a
  central difference of re-solved fits (each perturbed field fitted again) to 1e-5 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf

torch = pytest.importorskip("torch")
pft = pytest.importorskip("pfields.torch")

from ..calibration.test_batched import assert_same_camera, batch_of, lenses  # noqa: E402


def tensors(field: pf.PerspectiveField, dtype=torch.float64) -> pf.PerspectiveField:
    return pf.PerspectiveField(
        torch.tensor(np.array(field.up), dtype=dtype),
        torch.tensor(np.array(field.latitude), dtype=dtype),
        torch.tensor(np.array(field.valid)),
    )


@pytest.mark.parametrize("model", ["pinhole", "unified", "brown_conrady", "kannala_brandt"])
def test_torch_items_equal_numpy_calibrate(model):
    cameras = lenses(model)
    out = pft.calibrate(tensors(batch_of(cameras)), model)
    assert isinstance(out.camera.fx, torch.Tensor)
    assert out.camera.fx.dtype == torch.float64
    assert out.converged.all()
    for i, cam in enumerate(cameras):
        alone = pf.calibrate(pf.perspective_field(cam), model).camera
        assert_same_camera(out.camera[i], alone)


def test_float32_fields_are_fitted_in_float64():
    cameras = lenses("pinhole")
    out = pft.calibrate(tensors(batch_of(cameras), torch.float32), "pinhole")
    assert out.camera.fx.dtype == torch.float64
    for i, cam in enumerate(cameras):  # the field's own float32 rounding bounds the fit
        assert abs(float(out.camera[i].roll) - cam.roll) < 1e-5
        assert float(out.camera[i].fx) == pytest.approx(cam.fx, rel=1e-5)


def small_problem():
    cameras = [
        pf.Pinhole.from_degrees(8, 6, vfov_deg=50, roll_deg=3, pitch_deg=10),
        pf.Pinhole.from_degrees(8, 6, vfov_deg=60, roll_deg=-5, pitch_deg=-15),
    ]
    fields = batch_of(cameras)
    start = pf.stack(cameras, like=torch.empty(0, dtype=torch.float64))
    return cameras, fields, start


def test_no_gradient_unless_the_fields_carry_one():
    _, fields, start = small_problem()
    out = pft.calibrate(tensors(fields), "pinhole", initial=start)
    assert not out.camera.fx.requires_grad


def test_gradcheck_of_the_cameras_in_the_fields():
    _, fields, start = small_problem()
    up = torch.tensor(np.array(fields.up)).requires_grad_(True)
    lat = torch.tensor(np.array(fields.latitude)).requires_grad_(True)
    valid = torch.tensor(np.array(fields.valid))

    def fit(up, lat):
        c = pft.calibrate(pf.PerspectiveField(up, lat, valid), "pinhole", initial=start).camera
        return torch.stack([c.roll, c.pitch, c.fx, c.cx, c.cy])

    assert torch.autograd.gradcheck(fit, (up, lat), eps=1e-6, atol=1e-5, rtol=1e-4, fast_mode=True)


def test_the_focal_gradient_equals_central_differences_of_refits():
    _, fields, start = small_problem()
    lat = torch.tensor(np.array(fields.latitude)).requires_grad_(True)
    up, valid = torch.tensor(np.array(fields.up)), torch.tensor(np.array(fields.valid))
    out = pft.calibrate(pf.PerspectiveField(up, lat, valid), "pinhole", initial=start)
    (grad,) = torch.autograd.grad(out.camera.fx.sum(), lat)
    h = 1e-6
    for index in [(0, 0, 0), (0, 3, 4), (1, 5, 7), (1, 2, 1)]:
        moved = []
        for sign in (1.0, -1.0):
            shifted = fields.latitude.copy()
            shifted[index] += sign * h
            fit = pf.calibrate_batch(
                pf.PerspectiveField(fields.up, shifted, fields.valid), "pinhole", initial=start
            )
            moved.append(np.asarray(fit.camera.fx).sum())
        numeric = (moved[0] - moved[1]) / (2 * h)
        assert float(grad[index]) == pytest.approx(numeric, rel=1e-5, abs=1e-6)
