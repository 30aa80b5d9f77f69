"""Loss targets of cameras of every sampled model, against the NumPy scalar path.

``field_targets`` (and the losses through it) computes the exact fields of cameras on the
generic route, on the outputs' device; the reference is ``pf.perspective_field`` of each
plain camera on the NumPy scalar path (the models' own fast paths: an independent route).
"""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pfields as pf  # noqa: E402
from pfields import torch as pft  # noqa: E402

from .conftest import cameras_of, sampled_models  # noqa: E402

#: The generic route equals the NumPy scalar path to 1e-9 rad in float64 (docs/backends.md).
F64_TOL = 1e-9
W, H = 20, 15

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _assert_equal_fields(up: torch.Tensor, lat: torch.Tensor, cams: list[pf.Camera]) -> None:
    assert tuple(up.shape) == (len(cams), H, W, 2)
    assert tuple(lat.shape) == (len(cams), H, W)
    for i, cam in enumerate(cams):
        ref = pf.perspective_field(cam)
        assert ref.valid.any()
        u, la = up[i].detach().cpu().double().numpy(), lat[i].detach().cpu().double().numpy()
        np.testing.assert_array_equal(np.isfinite(la), ref.valid)
        np.testing.assert_array_equal(np.isfinite(u).all(-1), ref.valid)
        v = ref.valid
        np.testing.assert_allclose(u[v], ref.up[v], rtol=0, atol=F64_TOL)
        np.testing.assert_allclose(la[v], ref.latitude[v], rtol=0, atol=F64_TOL)


@pytest.mark.parametrize("model", sampled_models())
def test_field_targets_of_cameras(model: str) -> None:
    cams = cameras_of(model, 4, seed=1, width=W, height=H)
    up, lat = pft.field_targets(cams, dtype=torch.float64)
    assert up.dtype == lat.dtype == torch.float64
    _assert_equal_fields(up, lat, cams)
    # a NumPy batch and a batch of tensors give the same targets
    for batch in (pf.stack(cams), pf.stack(cams, like=torch.empty(0, dtype=torch.float64))):
        up2, lat2 = pft.field_targets(batch, dtype=torch.float64)
        torch.testing.assert_close(up2, up, rtol=0, atol=0, equal_nan=True)
        torch.testing.assert_close(lat2, lat, rtol=0, atol=0, equal_nan=True)
    # one camera alone: to rounding (the distortion models' Newton iterates the points
    # left unconverged apart, so the batch's make-up can change the last bit)
    one_up, one_lat = pft.field_targets(cams[2], dtype=torch.float64)
    torch.testing.assert_close(one_up, up[2:3], rtol=0, atol=1e-13, equal_nan=True)
    torch.testing.assert_close(one_lat, lat[2:3], rtol=0, atol=1e-13, equal_nan=True)


@pytest.mark.parametrize("model", sampled_models())
def test_losses_of_cameras_equal_losses_of_their_fields(model: str) -> None:
    cams = cameras_of(model, 3, seed=2, width=W, height=H)
    fields = [pf.perspective_field(c) for c in cams]
    gen = torch.Generator().manual_seed(0)
    up_logits = torch.randn(3, pft.UP_BINS + 1, H, W, generator=gen)
    lat_logits = torch.randn(3, pft.LATITUDE_BINS, H, W, generator=gen)
    from_cameras = pft.perspective_loss(up_logits, lat_logits, cams)
    from_fields = pft.perspective_loss(up_logits, lat_logits, fields)
    torch.testing.assert_close(from_cameras, from_fields, rtol=1e-12, atol=0)
    # the bins of the camera targets are those of the fields
    up_c, lat_c = pft.field_targets(cams)
    up_f, lat_f = pft.field_targets(fields)
    assert torch.equal(
        pft.encode_up_bins(torch.nan_to_num(up_c)), pft.encode_up_bins(torch.nan_to_num(up_f))
    )
    assert torch.equal(pft.encode_latitude_bins(lat_c), pft.encode_latitude_bins(lat_f))
    up = torch.nn.functional.normalize(torch.randn(3, 2, H, W, generator=gen), dim=1)
    sin_lat = torch.rand(3, 1, H, W, generator=gen) * 2 - 1
    torch.testing.assert_close(
        pft.perspective_regression_loss(up.double(), sin_lat.double(), cams),
        pft.perspective_regression_loss(up.double(), sin_lat.double(), fields),
        rtol=1e-9,
        atol=0,
    )


def test_mixed_models_keep_their_order() -> None:
    models = sampled_models()
    cams = [cameras_of(models[k % len(models)], 1, seed=k, width=W, height=H)[0] for k in range(7)]
    up, lat = pft.field_targets(cams, dtype=torch.float64)
    _assert_equal_fields(up, lat, cams)


def test_float32_targets_are_computed_in_float32() -> None:
    cams = cameras_of("unified", 2, seed=3, width=W, height=H)
    up, lat = pft.field_targets(cams)  # float32 by default
    assert up.dtype == lat.dtype == torch.float32
    ref_up, ref_lat = pft.field_targets(cams, dtype=torch.float64)
    torch.testing.assert_close(torch.isfinite(lat), torch.isfinite(ref_lat))
    ok = torch.isfinite(ref_lat)
    assert (lat.double() - ref_lat)[ok].abs().max() < 1e-5
    assert (up.double() - ref_up)[ok].abs().max() < 1e-4  # up ill-conditioned near the zenith


def test_targets_of_tensor_cameras_keep_the_graph() -> None:
    # a camera whose focal length records gradients: the regression loss is differentiable
    # in it, and its gradient is the central difference of the loss of plain cameras
    cam = cameras_of("unified", 1, seed=4, width=W, height=H)[0]
    gen = torch.Generator().manual_seed(1)
    up = torch.nn.functional.normalize(torch.randn(1, 2, H, W, generator=gen, dtype=torch.float64))
    sin_lat = torch.rand(1, 1, H, W, generator=gen, dtype=torch.float64)
    fx = torch.tensor(cam.fx, dtype=torch.float64, requires_grad=True)
    loss = pft.perspective_regression_loss(up, sin_lat, [cam.replace(fx=fx)])
    loss.backward()
    assert fx.grad is not None
    h = 1e-5 * cam.fx

    def plain(v: float) -> float:
        return float(pft.perspective_regression_loss(up, sin_lat, [cam.replace(fx=v)]))

    fd = (plain(cam.fx + h) - plain(cam.fx - h)) / (2 * h)
    assert abs(float(fx.grad) - fd) <= 1e-6 * max(1.0, abs(fd))


def test_param_targets_of_batches_and_lists() -> None:
    cams = cameras_of("double_sphere", 3, seed=5, width=W, height=H)
    rows = pft.param_targets(cams)
    assert rows.shape == (3, 5)
    torch.testing.assert_close(pft.param_targets(pf.stack(cams)), rows, rtol=0, atol=0)
    tensor_batch = pf.stack(cams, like=torch.empty(0, dtype=torch.float64))
    torch.testing.assert_close(pft.param_targets(tensor_batch), rows, rtol=0, atol=0)
    torch.testing.assert_close(pft.param_targets([cams[0], pf.stack(cams[1:])]), rows)
    assert float(rows[1, 0]) == pytest.approx(cams[1].roll / (np.pi / 2), abs=1e-7)
    assert float(rows[1, 2]) == pytest.approx(pf.general_vfov(cams[1]) / (np.pi / 2), abs=1e-7)


def test_bad_targets_rejected() -> None:
    cam = cameras_of("pinhole", 1, seed=6, width=W, height=H)[0]
    other = cameras_of("pinhole", 1, seed=6, width=W + 1, height=H)[0]
    with pytest.raises(pf.InvalidInputError, match="share one image size"):
        pft.field_targets([cam, other])
    with pytest.raises(pf.InvalidTypeError, match="a camera, a list of either"):
        pft.field_targets([cam, pf.perspective_field(cam)])
    with pytest.raises(pf.InvalidTypeError, match="got list"):
        pft.field_targets([])
    with pytest.raises(pf.InvalidTypeError, match="got str"):
        pft.field_targets("camera")  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidInputError, match="must have shape"):
        pft.perspective_loss(torch.zeros(1, 73, H, W - 1), torch.zeros(1, 180, H, W), [cam])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_targets_on_the_gpu() -> None:
    cams = cameras_of("unified", 3, seed=7, width=W, height=H)
    up, lat = pft.field_targets(cams, device=torch.device("cuda"), dtype=torch.float64)
    assert up.device.type == lat.device.type == "cuda"
    _assert_equal_fields(up, lat, cams)
