"""Differentiable torch fields against the NumPy reference (pfields.perspective_field)."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import pfields as pf  # noqa: E402
from pfields import testing as pft_testing  # noqa: E402
from pfields import torch as pft  # noqa: E402

# float64 closed forms agree to 1e-10 rad (same formulas, different evaluation order);
# float32 to 1e-5 rad; the finite-difference route has an O(h²) = 1e-10 truncation error
# plus round-off ~1e-16 / h, so 1e-8 rad.
F64_TOL = 1e-10
F32_TOL = 1e-5
FD_TOL = 1e-8


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return np.abs(np.arctan2(cross, dot))


def _compare(field: pf.PerspectiveField, up: np.ndarray, lat: np.ndarray, tol: float) -> None:
    v = field.valid
    assert v.any()
    assert _angle(up[v], field.up[v]).max() <= tol
    assert np.abs(lat[v] - field.latitude[v]).max() <= tol


pinholes = pft_testing.cameras(["pinhole"], max_size=24)


@given(cam=pinholes)
def test_closed_form_matches_numpy_float64(cam: pf.Pinhole) -> None:
    params = pft.params_from_camera(cam)
    up, lat = pft.perspective_field(params, height=cam.height, width=cam.width)
    assert up.dtype == torch.float64
    assert up.shape == (cam.height, cam.width, 2)
    _compare(pf.perspective_field(cam), up.numpy(), lat.numpy(), F64_TOL)


@given(cam=pinholes)
@settings(max_examples=20)
def test_closed_form_float32(cam: pf.Pinhole) -> None:
    params = pft.params_from_camera(cam, dtype=torch.float32)
    up, lat = pft.perspective_field(params, height=cam.height, width=cam.width)
    assert up.dtype == torch.float32
    assert lat.dtype == torch.float32
    _compare(pf.perspective_field(cam), up.double().numpy(), lat.double().numpy(), F32_TOL)


def test_batched_and_five_parameter_form() -> None:
    cams = [
        pf.Pinhole.from_degrees(20, 14, vfov_deg=50, roll_deg=10, pitch_deg=-20),
        pf.Pinhole.from_degrees(20, 14, vfov_deg=90, roll_deg=-40, pitch_deg=35, cx=7.0),
        pf.Pinhole.from_degrees(20, 14, vfov_deg=30, roll_deg=170, pitch_deg=80, cy=2.0),
    ]
    six = torch.stack([pft.params_from_camera(c) for c in cams]).reshape(3, 1, 6)
    five = six[..., [0, 1, 2, 4, 5]]  # fx == fy
    up6, lat6 = pft.perspective_field(six, height=14, width=20)
    up5, lat5 = pft.perspective_field(five, height=14, width=20)
    assert up6.shape == (3, 1, 14, 20, 2)
    assert lat6.shape == (3, 1, 14, 20)
    torch.testing.assert_close(up5, up6, rtol=0, atol=0)
    torch.testing.assert_close(lat5, lat6, rtol=0, atol=0)
    for i, cam in enumerate(cams):
        _compare(pf.perspective_field(cam), up6[i, 0].numpy(), lat6[i, 0].numpy(), F64_TOL)


def test_sign_conventions() -> None:
    # upright camera: up (0, -1) everywhere; latitude at the principal point = pitch
    params = torch.tensor([0.0, 0.3, 40.0, 20.5, 15.5], dtype=torch.float64)
    up, lat = pft.perspective_field(params, height=31, width=41)
    assert abs(float(lat[15, 20]) - 0.3) < 1e-12
    # roll > 0 tilts up to the image left: up = (-sin r, -cos r) at the principal point
    params = torch.tensor([0.25, 0.0, 40.0, 20.5, 15.5], dtype=torch.float64)
    up, _ = pft.perspective_field(params, height=31, width=41)
    expected = torch.tensor([-math.sin(0.25), -math.cos(0.25)], dtype=torch.float64)
    torch.testing.assert_close(up[15, 20], expected, rtol=0, atol=1e-12)
    a = pft.up_direction(torch.tensor(0.25), torch.tensor(0.3))
    ref = pf.up_direction(0.25, 0.3)
    np.testing.assert_allclose(a.numpy(), ref, rtol=0, atol=1e-7)


@given(cam=pinholes)
@settings(max_examples=20)
def test_generic_pinhole_matches_numpy(cam: pf.Pinhole) -> None:
    project, unproject = pft.pinhole_projection(cam.fx, cam.fy, cam.cx, cam.cy)
    up, lat = pft.perspective_field_generic(
        project, unproject, cam.roll, cam.pitch, height=cam.height, width=cam.width
    )
    _compare(pf.perspective_field(cam), up.numpy(), lat.numpy(), FD_TOL)


@given(cam=pft_testing.cameras(["unified"], max_size=24))
@settings(max_examples=20)
def test_generic_unified_matches_numpy(cam: pf.UnifiedSpherical) -> None:
    project, unproject = pft.unified_projection(cam.fx, cam.fy, cam.cx, cam.cy, cam.xi)
    up, lat = pft.perspective_field_generic(
        project, unproject, cam.roll, cam.pitch, height=cam.height, width=cam.width
    )
    ref = pf.perspective_field(cam)
    # compare where numpy says valid and the torch lift is finite (same domain)
    finite = np.isfinite(lat.numpy()) & np.isfinite(up.numpy()).all(-1)
    assert (finite | ~ref.valid).all()
    _compare(ref, up.numpy(), lat.numpy(), FD_TOL)


def test_gradcheck_closed_form() -> None:
    params = torch.tensor(
        [[0.2, -0.3, 9.0, 3.2, 2.1], [-1.0, 0.6, 5.0, 2.0, 3.5]],
        dtype=torch.float64,
        requires_grad=True,
    )
    assert torch.autograd.gradcheck(
        lambda p: pft.perspective_field(p, height=5, width=6), (params,)
    )


def test_gradcheck_generic() -> None:
    intr = torch.tensor([9.0, 8.0, 3.2, 2.1, 0.7], dtype=torch.float64, requires_grad=True)
    angles = torch.tensor([0.2, -0.3], dtype=torch.float64, requires_grad=True)

    def field(intr: torch.Tensor, angles: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        project, unproject = pft.unified_projection(*intr.unbind())
        return pft.perspective_field_generic(
            project, unproject, angles[0], angles[1], height=4, width=5, step=1e-3
        )

    assert torch.autograd.gradcheck(field, (intr, angles), atol=1e-5)


def test_generic_gradient_matches_closed_form() -> None:
    # d(field)/d(params) through finite differences ≈ the closed form's autograd gradient
    p = torch.tensor([0.3, -0.2, 30.0, 30.0, 11.0, 8.0], dtype=torch.float64)
    p1 = p.clone().requires_grad_(True)
    up, lat = pft.perspective_field(p1, height=16, width=24)
    (up[..., 0].sum() + lat.sum()).backward()
    p2 = p.clone().requires_grad_(True)
    project, unproject = pft.pinhole_projection(p2[2], p2[3], p2[4], p2[5])
    up2, lat2 = pft.perspective_field_generic(project, unproject, p2[0], p2[1], height=16, width=24)
    (up2[..., 0].sum() + lat2.sum()).backward()
    assert p1.grad is not None
    assert p2.grad is not None
    torch.testing.assert_close(p2.grad, p1.grad, rtol=1e-6, atol=1e-8)


def _fit(target: pf.PerspectiveField, initial: pf.Pinhole) -> pf.Pinhole:
    """Gradient-based fit (L-BFGS on autograd gradients) of a pinhole to a field."""
    up_t = torch.from_numpy(np.array(target.up))
    lat_t = torch.from_numpy(np.array(target.latitude))
    x = torch.tensor(
        [initial.roll, initial.pitch, math.log(initial.fx), initial.cx, initial.cy],
        dtype=torch.float64,
        requires_grad=True,
    )
    opt = torch.optim.LBFGS(
        [x],
        lr=1,
        max_iter=500,
        tolerance_grad=1e-15,
        tolerance_change=1e-18,
        line_search_fn="strong_wolfe",
    )

    def closure() -> torch.Tensor:
        opt.zero_grad()
        params = torch.stack([x[0], x[1], torch.exp(x[2]), x[3], x[4]])
        up, lat = pft.perspective_field(params, height=target.height, width=target.width)
        cross = up[..., 0] * up_t[..., 1] - up[..., 1] * up_t[..., 0]
        dot = (up * up_t).sum(-1)
        loss = (torch.atan2(cross, dot) ** 2).mean() + ((lat - lat_t) ** 2).mean()
        loss.backward()
        return loss

    for _ in range(3):
        opt.step(closure)
    r, p, logf, cx, cy = (float(v) for v in x.detach())
    f = math.exp(logf)
    return pf.Pinhole(target.width, target.height, f, f, cx, cy, roll=r, pitch=p)


FIT_CASES = [(10.0, -20.0, 60.0, 3.0, -2.0), (-30.0, 35.0, 45.0, -4.0, 5.0)]


def _truth(roll_deg: float, pitch_deg: float, vfov_deg: float, dx: float, dy: float) -> pf.Pinhole:
    w, h = 40, 30
    return pf.Pinhole.from_degrees(
        w,
        h,
        vfov_deg=vfov_deg,
        roll_deg=roll_deg,
        pitch_deg=pitch_deg,
        cx=w / 2 + dx,
        cy=h / 2 + dy,
    )


@pytest.mark.parametrize("case", FIT_CASES)
def test_gradient_descent_recovers_camera(case: tuple[float, ...]) -> None:
    truth = _truth(*case)
    fit = _fit(pf.perspective_field(truth), pf.Pinhole.from_degrees(40, 30, vfov_deg=70))
    assert abs(fit.roll - truth.roll) < 1e-6
    assert abs(fit.pitch - truth.pitch) < 1e-6
    assert abs(fit.fx / truth.fx - 1) < 1e-6
    assert abs(fit.cx - truth.cx) < 1e-4
    assert abs(fit.cy - truth.cy) < 1e-4


def _calibrate():
    """``pf.calibrate`` when the calibrate helper is present (it lands on another branch)."""
    fn = getattr(pf, "calibrate", None)
    if fn is None or not callable(fn):
        try:
            from pfields.calibration import calibrate as fn
        except ImportError:
            return None
    return fn


@pytest.mark.skipif(_calibrate() is None, reason="pf.calibrate not on this branch")
@pytest.mark.parametrize("case", FIT_CASES)
def test_gradient_descent_agrees_with_calibrate(case: tuple[float, ...]) -> None:
    field = pf.perspective_field(_truth(*case))
    fit = _fit(field, pf.Pinhole.from_degrees(40, 30, vfov_deg=70))
    res = _calibrate()(field)
    assert res.success
    cam = res.camera
    assert abs(cam.roll - fit.roll) < 1e-5
    assert abs(cam.pitch - fit.pitch) < 1e-5
    assert abs(cam.fy / fit.fy - 1) < 1e-5
    assert abs(cam.cx - fit.cx) < 1e-3
    assert abs(cam.cy - fit.cy) < 1e-3


def test_camera_round_trip() -> None:
    cam = pf.Pinhole(30, 20, 25.0, 27.0, 14.0, 11.0, roll=0.1, pitch=-0.2)
    back = pft.camera_from_params(pft.params_from_camera(cam), height=20, width=30)
    assert back == cam


@given(shape=st.sampled_from([(3,), (2, 4)]))
@settings(max_examples=4)
def test_bad_params_rejected(shape: tuple[int, ...]) -> None:
    with pytest.raises(pf.InvalidInputError, match=r"params must have shape \(\.\.\., 5\)"):
        pft.perspective_field(torch.zeros(shape), height=4, width=4)


def test_bad_arguments_rejected() -> None:
    p = torch.tensor([0.0, 0.0, 10.0, 2.0, 2.0])
    with pytest.raises(pf.InvalidInputError, match="height must be a positive int"):
        pft.perspective_field(p, height=0, width=4)
    with pytest.raises(pf.InvalidTypeError, match=r"params must be a torch\.Tensor"):
        pft.perspective_field(np.zeros(5), height=4, width=4)  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidTypeError, match="Pinhole"):
        pft.params_from_camera(pf.Equirectangular.panorama(8, 4))  # type: ignore[arg-type]
    project, unproject = pft.pinhole_projection(10.0, 10.0, 2.0, 2.0)
    with pytest.raises(pf.InvalidInputError, match="step must be > 0"):
        pft.perspective_field_generic(project, unproject, 0.0, 0.0, height=4, width=4, step=0)
