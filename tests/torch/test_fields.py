"""pft.perspective_field (parameter vectors of pinholes) against the NumPy path.

``pft.perspective_field`` is a thin packing of ``(roll, pitch, f, cx, cy)`` vectors into a
``pf.Pinhole`` batch with tensor parameters; every formula is the camera's. These tests pin
the packing (shapes, dtypes, the five- and six-parameter forms, errors), the agreement with
the NumPy scalar path (an independent route: the pinhole's separable grid formulas), and
the gradients against central differences of that NumPy path.
"""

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

# float64: the generic route equals the NumPy scalar path to 1e-9 rad (docs/backends.md;
# measured 3e-15 here). float32 computes every stage in float32: latitudes within 1e-6 rad
# (measured 3.5e-7 over 300 random 40×30 cameras), up vectors within 1e-6 rad / cos(latitude)
# (measured 2.6e-7 / cos φ: the up vector's direction is ill-conditioned next to the zenith
# and nadir, 1.6e-5 rad at 0.27° from the zenith; 6e-6 rad wherever |φ| < 89°).
F64_TOL = 1e-9
F32_LATITUDE_TOL = 1e-6
F32_UP_COS_TOL = 1e-6

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cross = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dot = (a * b).sum(-1)
    return np.abs(np.arctan2(cross, dot))


def _compare(field: pf.PerspectiveField, up: np.ndarray, lat: np.ndarray, tol: float) -> None:
    """Same validity (NaN exactly where invalid), up and latitude within ``tol`` rad."""
    v = field.valid
    assert v.any()
    np.testing.assert_array_equal(np.isfinite(lat), v)
    np.testing.assert_array_equal(np.isfinite(up).all(-1), v)
    assert _angle(up[v], field.up[v]).max() <= tol
    assert np.abs(lat[v] - field.latitude[v]).max() <= tol


pinholes = pft_testing.cameras(["pinhole"], max_size=24)


@given(cam=pinholes)
def test_matches_numpy_float64(cam: pf.Pinhole) -> None:
    params = pft.params_from_camera(cam)
    up, lat = pft.perspective_field(params, height=cam.height, width=cam.width)
    assert up.dtype == torch.float64
    assert up.shape == (cam.height, cam.width, 2)
    assert lat.shape == (cam.height, cam.width)
    _compare(pf.perspective_field(cam), up.numpy(), lat.numpy(), F64_TOL)


@given(cam=pft_testing.cameras(["pinhole"], max_size=24, vfov=(0.2, 2.8)))
@settings(max_examples=30)
def test_float32(cam: pf.Pinhole) -> None:
    params = pft.params_from_camera(cam, dtype=torch.float32)
    up, lat = pft.perspective_field(params, height=cam.height, width=cam.width)
    assert up.dtype == torch.float32
    assert lat.dtype == torch.float32
    ref = pf.perspective_field(cam)
    # float32 may decide a pixel next to the zenith otherwise (at most the four around it)
    ok = np.isfinite(lat.numpy()) & ref.valid
    assert ok.sum() >= ref.valid.sum() - 4
    lat_error = np.abs(lat.double().numpy()[ok] - ref.latitude[ok])
    up_error = _angle(up.double().numpy()[ok], ref.up[ok])
    assert lat_error.max() <= F32_LATITUDE_TOL
    assert (up_error * np.cos(ref.latitude[ok])).max() <= F32_UP_COS_TOL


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
    # the same as the stacked cameras on the generic route, bit for bit
    field = pf.perspective_field(pf.stack(cams, like=torch.empty(0, dtype=torch.float64)))
    torch.testing.assert_close(up6[:, 0], field.up, rtol=0, atol=0, equal_nan=True)


def test_integer_params_become_float64() -> None:
    up, lat = pft.perspective_field(torch.tensor([0, 0, 10, 4, 3]), height=6, width=8)
    assert up.dtype == lat.dtype == torch.float64


def test_sign_conventions() -> None:
    # upright camera: latitude at the principal point = pitch
    params = torch.tensor([0.0, 0.3, 40.0, 20.5, 15.5], dtype=torch.float64)
    up, lat = pft.perspective_field(params, height=31, width=41)
    assert abs(float(lat[15, 20]) - 0.3) < 1e-12
    # roll > 0 tilts up to the image left: up = (-sin r, -cos r) at the principal point
    params = torch.tensor([0.25, 0.0, 40.0, 20.5, 15.5], dtype=torch.float64)
    up, _ = pft.perspective_field(params, height=31, width=41)
    expected = torch.tensor([-math.sin(0.25), -math.cos(0.25)], dtype=torch.float64)
    torch.testing.assert_close(up[15, 20], expected, rtol=0, atol=1e-12)


def test_undefined_pixels_are_nan_with_finite_gradients() -> None:
    # looking straight up with the principal point on a pixel centre: the zenith is imaged
    # there, the field is undefined at that pixel only
    p = torch.tensor([0.1, math.pi / 2, 10.0, 2.5, 2.5], dtype=torch.float64, requires_grad=True)
    up, lat = pft.perspective_field(p, height=5, width=5)
    ref = pf.perspective_field(pft.camera_from_params(p, height=5, width=5))
    assert not ref.valid[2, 2]
    assert ref.valid.sum() == 24
    _compare(ref, up.detach().numpy(), lat.detach().numpy(), F64_TOL)
    ok = torch.isfinite(lat)
    (up[ok].sum() + lat[ok].sum()).backward()
    assert p.grad is not None
    assert torch.isfinite(p.grad).all()


def test_gradcheck() -> None:
    params = torch.tensor(
        [[0.2, -0.3, 9.0, 3.2, 2.1], [-1.0, 0.6, 5.0, 2.0, 3.5]],
        dtype=torch.float64,
        requires_grad=True,
    )
    assert torch.autograd.gradcheck(
        lambda p: pft.perspective_field(p, height=5, width=6), (params,)
    )


def test_gradient_matches_central_differences_of_numpy() -> None:
    # autograd through the torch route vs a central difference of the NumPy scalar path
    p = np.array([0.3, -0.2, 30.0, 33.0, 11.0, 8.0])
    rng = np.random.default_rng(0)
    w_up, w_lat = rng.normal(size=(16, 24, 2)), rng.normal(size=(16, 24))

    def numpy_loss(v: np.ndarray) -> float:
        cam = pf.Pinhole(24, 16, v[2], v[3], v[4], v[5], roll=v[0], pitch=v[1])
        f = pf.perspective_field(cam)
        assert f.valid.all()
        return float((f.up * w_up).sum() + (f.latitude * w_lat).sum())

    t = torch.tensor(p, requires_grad=True)
    up, lat = pft.perspective_field(t, height=16, width=24)
    ((up * torch.from_numpy(w_up)).sum() + (lat * torch.from_numpy(w_lat)).sum()).backward()
    assert t.grad is not None
    for k in range(6):
        h = 1e-6 * max(1.0, abs(p[k]))
        e = np.zeros(6)
        e[k] = h
        fd = (numpy_loss(p + e) - numpy_loss(p - e)) / (2 * h)
        assert math.isclose(float(t.grad[k]), fd, rel_tol=1e-5, abs_tol=1e-6), (k, fd)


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


@pytest.mark.parametrize("case", FIT_CASES)
def test_gradient_descent_agrees_with_calibrate(case: tuple[float, ...]) -> None:
    field = pf.perspective_field(_truth(*case))
    fit = _fit(field, pf.Pinhole.from_degrees(40, 30, vfov_deg=70))
    res = pf.calibrate(field)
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
    assert pft.params_from_camera(cam, dtype=torch.float32).dtype == torch.float32


@given(shape=st.sampled_from([(3,), (2, 4), ()]))
@settings(max_examples=4)
def test_bad_params_rejected(shape: tuple[int, ...]) -> None:
    with pytest.raises(pf.InvalidInputError, match=r"params must have shape \(\.\.\., 5\)"):
        pft.perspective_field(torch.zeros(shape), height=4, width=4)


def test_bad_arguments_rejected() -> None:
    p = torch.tensor([0.0, 0.0, 10.0, 2.0, 2.0])
    with pytest.raises(pf.InvalidInputError, match=r"height must be a whole number .* got 0"):
        pft.perspective_field(p, height=0, width=4)
    with pytest.raises(pf.InvalidInputError, match=r"fx\[1\] must lie in \(0, 1e\+12\].*got -10"):
        pft.perspective_field(
            torch.stack([p, p * torch.tensor([1, 1, -1, 1, 1])]), height=4, width=4
        )
    with pytest.raises(pf.InvalidInputError, match="at least one camera"):
        pft.perspective_field(torch.zeros(0, 5), height=4, width=4)
    with pytest.raises(pf.InvalidTypeError, match=r"params must be a torch\.Tensor"):
        pft.perspective_field(np.zeros(5), height=4, width=4)  # type: ignore[arg-type]
    with pytest.raises(pf.InvalidTypeError, match="Pinhole"):
        pft.params_from_camera(pf.Equirectangular.panorama(8, 4))  # type: ignore[arg-type]
    batch = pf.stack([pf.Pinhole.from_degrees(8, 6, vfov_deg=60)] * 2)
    with pytest.raises(pf.InvalidInputError, match="one camera; got a batch of 2"):
        pft.params_from_camera(batch)
    with pytest.raises(pf.InvalidInputError, match=r"shape \(5,\) or \(6,\); got \(2, 5\)"):
        pft.camera_from_params(torch.zeros(2, 5), height=4, width=4)


@pytest.mark.parametrize(
    ("name", "replacement"),
    [
        ("perspective_field_generic", "method='finite_difference'"),
        ("pinhole_projection", "pfields.Pinhole"),
        ("unified_projection", "pfields.UnifiedSpherical"),
        ("up_direction", "camera.up_direction"),
    ],
)
def test_retired_names_say_what_replaces_them(name: str, replacement: str) -> None:
    assert name not in pft.__all__
    with pytest.raises(AttributeError, match=f"retired in pfields 0.2.*{replacement}"):
        getattr(pft, name)
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        pft.no_such_name  # noqa: B018
