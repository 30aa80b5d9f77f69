"""The radial lens models (FOV, division, EUCM, double sphere) on every route.

- At the fold, the image circle and the double sphere's ``MAX_RADIUS`` (issue 26): a pixel
  valid under ``unproject`` has a ray that ``project`` finds valid and images back at the
  pixel (within 1e-9 of its radius, in focal lengths, at least one), on the NumPy scalar
  path and on torch, for lenses drawn across each model's domain; the division lens's
  band of invalid pixels next to its fold is as wide as its docstring says.
- Batches holding the special parameter values (``ω = 0``, ``k1 = 0``, ``α ∈ {0, 1}``,
  ``ξ = 0``) beside others equal each plain camera, on NumPy and torch.
- Autograd gradients in every own parameter equal central differences of the NumPy path;
  at ``ω = 0`` the FOV field's derivative in ``ω`` is 0 (the field is even in ``ω``).
- float32 on the generic route stays within the bound ``docs/cameras.md`` states.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf

from .conftest import angle_between, assert_field_equal, loss_numpy, numpy_of

try:
    import torch
except ImportError:  # the NumPy tests run without torch; the torch ones skip
    torch = None

needs_torch = pytest.mark.skipif(torch is None, reason="needs torch")
F64 = None if torch is None else torch.empty(0, dtype=torch.float64)
F32 = None if torch is None else torch.empty(0, dtype=torch.float32)
RADIAL = ("fov", "division", "eucm", "double_sphere")
#: The round trip pixel → ray → pixel, relative to ``max(r, 1)`` focal lengths.
ROUND_TRIP = 1e-9


# -- issue 26: validity agrees at the fold ---------------------------------------------------


def _lens(model: str, params: dict[str, float], f: float, aspect: float, c: tuple[float, float]):
    cls = pf.cameras.MODELS[model]
    return cls(100, 80, f, f * aspect, c[0], c[1], **params)


@st.composite
def lenses(draw: st.DrawFn, model: str):
    """A lens of ``model`` across its domain (most with a fold or image circle)."""
    if model == "division":
        sign = draw(st.sampled_from([1.0, 1.0, 1.0, -1.0]))
        params = {"k1": sign * 10 ** draw(st.floats(-4, 3))}
    elif model == "fov":
        params = {"omega": draw(st.floats(1e-3, 3.0))}
    elif model == "eucm":
        params = {"alpha": draw(st.floats(0.0, 1.0)), "beta": 10 ** draw(st.floats(-2, 1))}
    else:
        params = {"xi": draw(st.floats(-0.99, 0.99)), "alpha": draw(st.floats(0.0, 1.0))}
    f = 10 ** draw(st.floats(0, 3))
    aspect = draw(st.floats(0.8, 1.25))
    c = (draw(st.floats(0, 100)), draw(st.floats(0, 80)))
    return _lens(model, params, f, aspect, c)


def _boundary(cam, d: np.ndarray, top: np.ndarray) -> np.ndarray:
    """Per direction ``d (n, 2)``: the pixel offset where unprojection turns invalid."""
    lo, hi = np.zeros(len(d)), top.copy()
    for _ in range(120):
        mid = 0.5 * (lo + hi)
        ok = cam.unproject(np.array([cam.cx, cam.cy]) + mid[:, None] * d)[1]
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return lo


def _pixels_near_the_limit(cam, seed: int) -> np.ndarray:
    """Pixels within 1e-16 … 1 (relative) inside the unprojection's limit, and past it.

    Lenses whose image reaches 1000 focal lengths (no fold before) get radii spread up to
    there instead.
    """
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * math.pi, 6)
    d = np.stack([np.cos(phi), np.sin(phi)], -1)
    top = 1e3 * np.hypot(cam.fx * d[:, 0], cam.fy * d[:, 1])  # 1000 focal lengths
    bounded = ~cam.unproject(np.array([cam.cx, cam.cy]) + top[:, None] * d)[1]
    edge = np.where(bounded, _boundary(cam, d, top), top)
    u = rng.uniform(0, 16, (6, 40))
    t = edge[:, None] * np.where(bounded[:, None], 1 - 10.0**-u, 10.0 ** -(u / 4))
    t = np.concatenate([t, edge[:, None], np.nextafter(edge, np.inf)[:, None]], axis=1)
    return np.array([cam.cx, cam.cy]) + t[..., None] * d[:, None, :]


def _check_round_trip(cam, xy, rays, valid, back, ok):
    rays, valid, back, ok = (numpy_of(a) for a in (rays, valid, back, ok))
    assert valid.any()
    assert ok.all(), xy[valid][~ok][:3]
    m = (xy[valid] - [cam.cx, cam.cy]) / [cam.fx, cam.fy]
    scale = np.maximum(np.hypot(m[:, 0], m[:, 1]), 1.0) * max(cam.fx, cam.fy)
    error = np.abs(back - xy[valid]).max(axis=-1)
    assert (error <= ROUND_TRIP * scale).all(), (error / scale).max()
    np.testing.assert_allclose(np.linalg.norm(rays[valid], axis=-1), 1.0, atol=1e-15)


@pytest.mark.parametrize("model", RADIAL)
@given(data=st.data())
def test_valid_pixels_have_valid_rays_that_image_back_near_the_fold(model, data):
    cam = data.draw(lenses(model))
    xy = _pixels_near_the_limit(cam, data.draw(st.integers(0, 2**31))).reshape(-1, 2)
    rays, valid = cam.unproject(xy)
    back, ok = cam.project(rays[valid])
    _check_round_trip(cam, xy, rays, valid, back, ok)
    if torch is None:  # the generic route's half runs where torch is (CI's torch step)
        return
    # the generic route (a camera whose parameters are torch tensors), its own validity
    own = {p.name: torch.tensor(getattr(cam, p.name), dtype=torch.float64) for p in cam.parameters}
    tcam = dataclasses.replace(cam, fx=torch.tensor(cam.fx, dtype=torch.float64), **own)
    rays_t, valid_t = tcam.unproject(torch.as_tensor(xy))
    back_t, ok_t = tcam.project(rays_t[valid_t])
    _check_round_trip(cam, xy, rays_t, valid_t, back_t, ok_t)


@pytest.mark.parametrize("k1", [1e-4, 0.01, 0.1, 1.0, 10.0, 1e3])
def test_the_division_band_next_to_the_fold_is_as_documented(k1):
    cam = pf.Division(2, 2, 1.0, 1.0, 0.0, 0.0, k1=k1)
    fold = 1 / math.sqrt(k1)
    edge = _boundary(cam, np.array([[1.0, 0.0]]), np.array([2 * fold]))[0]
    band = 5e-7 * (1 + 4 * k1) / max(math.sqrt(k1), k1)
    assert fold * (1 - 1.01 * band) < edge < fold * (1 - 0.99 * band)
    assert cam.max_angle == pytest.approx(math.atan(0.5 / math.sqrt(k1)), rel=1e-14)


def test_double_sphere_pixels_end_a_hair_inside_max_radius():
    cam = pf.DoubleSphere(2, 2, 1.0, 1.0, 0.0, 0.0, xi=0.3, alpha=0.2)
    edge = _boundary(cam, np.array([[0.0, 1.0]]), np.array([2e3]))[0]
    assert edge == pytest.approx(cam.MAX_RADIUS * (1 - 1e-8), rel=1e-15)
    ray = cam.unproject(np.array([0.0, edge]))[0]
    back, ok = cam.project(ray)
    assert ok
    assert back[1] == pytest.approx(edge, rel=1e-12)


# -- batches with the special values -------------------------------------------------------

SPECIAL = {
    "fov": [{"omega": 0.0}, {"omega": 0.7}, {"omega": 1e-3}, {"omega": 3.0}],
    "division": [{"k1": 0.0}, {"k1": -0.3}, {"k1": 0.1}, {"k1": -20.0}],
    "eucm": [
        {"alpha": 0.0, "beta": 1.0},
        {"alpha": 1.0, "beta": 1.0},
        {"alpha": 0.6, "beta": 0.0},
        {"alpha": 0.4, "beta": 1.5},
    ],
    "double_sphere": [
        {"xi": 0.0, "alpha": 0.0},
        {"xi": -0.3, "alpha": 1.0},
        {"xi": 0.0, "alpha": 0.6},
        {"xi": 0.99, "alpha": 0.5},
    ],
}


def _special_cameras(model):
    cls = pf.cameras.MODELS[model]
    return [
        cls.sample(24, 18, vfov=1.6, roll=0.2 * i, pitch=0.3 - 0.2 * i, cx=12.5, cy=8.0, **p)
        for i, p in enumerate(SPECIAL[model])
    ]


@pytest.mark.parametrize(
    "like", [pytest.param(None, id="numpy"), pytest.param(F64, id="torch", marks=needs_torch)]
)
@pytest.mark.parametrize("model", RADIAL)
def test_batches_with_the_special_values_equal_each_camera(model, like):
    cams = _special_cameras(model)
    batch = pf.stack(cams, like=like)
    field = pf.perspective_field(batch)
    rng = np.random.default_rng(8)
    xy = rng.uniform(-3, [27, 21], (len(cams), 60, 2))
    s = rng.normal(size=(len(cams), 60, 3))
    rays, valid = batch.unproject(xy if like is None else torch.as_tensor(xy))
    pixels, ok = batch.project(s if like is None else torch.as_tensor(s))
    for i, cam in enumerate(cams):
        want = pf.perspective_field(cam)
        assert want.valid.sum() > 100
        assert_field_equal(field[i], want)
        want_rays, want_valid = cam.unproject(xy[i])
        np.testing.assert_array_equal(numpy_of(valid[i]), want_valid)
        np.testing.assert_allclose(numpy_of(rays[i])[want_valid], want_rays[want_valid], atol=1e-12)
        want_pixels, want_ok = cam.project(s[i])
        np.testing.assert_array_equal(numpy_of(ok[i]), want_ok)
        np.testing.assert_allclose(numpy_of(pixels[i])[want_ok], want_pixels[want_ok], atol=1e-9)


# -- gradients in every own parameter --------------------------------------------------------


def _inner_valid(cam):
    base = pf.perspective_field(cam)
    valid = base.valid.copy()
    valid[1:] &= base.valid[:-1]
    valid[:-1] &= base.valid[1:]
    valid[:, 1:] &= base.valid[:, :-1]
    valid[:, :-1] &= base.valid[:, 1:]
    return base, valid


@needs_torch
@pytest.mark.parametrize(
    ("model", "params"),
    [
        ("fov", {"omega": 0.8}),
        ("fov", {"omega": 0.02}),
        ("division", {"k1": -0.25}),
        ("division", {"k1": 0.08}),
        ("eucm", {"alpha": 0.6, "beta": 1.2}),
        ("eucm", {"alpha": 0.35, "beta": 0.7}),
        ("double_sphere", {"xi": -0.2, "alpha": 0.6}),
        ("double_sphere", {"xi": 0.3, "alpha": 0.3}),
    ],
)
def test_gradients_in_every_own_parameter_equal_central_differences(model, params):
    cls = pf.cameras.MODELS[model]
    vfov = min(2.2, 0.85 * cls.max_vfov(params))
    cam = cls.sample(24, 18, vfov=vfov, roll=0.3, pitch=0.4, cx=13.0, cy=8.5, **params)
    base, valid = _inner_valid(cam)
    rng = np.random.default_rng(9)
    weights = (rng.normal(size=base.up.shape), rng.normal(size=base.latitude.shape))
    mask = torch.as_tensor(valid)
    for name, v in params.items():
        t = torch.tensor(v, dtype=torch.float64, requires_grad=True)
        field = pf.perspective_field(dataclasses.replace(cam, **{name: t}))
        loss = (field.up[mask] * torch.as_tensor(weights[0])[mask]).sum()
        loss = loss + (field.latitude[mask] * torch.as_tensor(weights[1])[mask]).sum()
        (grad,) = torch.autograd.grad(loss, t)
        h = 1e-6 * max(1.0, abs(v))
        fd = (
            loss_numpy(cam.replace(**{name: v + h}), weights, valid)
            - loss_numpy(cam.replace(**{name: v - h}), weights, valid)
        ) / (2 * h)
        assert math.isclose(float(grad), fd, rel_tol=1e-5, abs_tol=1e-5 * max(1.0, abs(fd))), (
            name,
            float(grad),
            fd,
        )


@needs_torch
def test_the_fov_field_is_even_in_omega_so_its_gradient_at_zero_is_zero():
    cam = pf.FieldOfView.from_fov(24, 18, 1.4, roll=0.2, pitch=0.3)
    _, valid = _inner_valid(cam)
    t = torch.tensor(0.0, dtype=torch.float64, requires_grad=True)
    field = pf.perspective_field(dataclasses.replace(cam, omega=t))
    mask = torch.as_tensor(valid)
    (field.up[mask].sum() + field.latitude[mask].sum()).backward()
    assert float(t.grad) == 0.0
    # the central difference agrees: the field of ω = ±h is the same (only ω ≥ 0 exists,
    # so the one-sided difference is O(h))
    h = 1e-4
    near = pf.perspective_field(cam.replace(omega=h))
    at = pf.perspective_field(cam)
    assert np.abs(near.latitude[valid] - at.latitude[valid]).max() < 1e-6
    # and every gradient stays finite in a batch that mixes ω = 0 with ω > 0
    w = torch.tensor([0.0, 0.6], dtype=torch.float64, requires_grad=True)
    batch = pf.stack([cam, cam.replace(omega=0.6)], like=F64)
    batch = dataclasses.replace(batch, omega=w)
    f = pf.perspective_field(batch)
    f.latitude[f.valid].sum().backward()
    assert torch.isfinite(w.grad).all()
    assert float(w.grad[0]) == 0.0


# -- float32 on the generic route ------------------------------------------------------------

#: The bounds docs/cameras.md states for the generic route in float32 (radians): the
#: latitude, and the up vector times cos(latitude) (the up vector is undefined at the
#: zenith and its error grows as 1/cos φ toward it).
F32_LATITUDE = 2e-6
F32_UP_COS = 4e-6


@needs_torch
@pytest.mark.parametrize("model", RADIAL)
def test_float32_generic_route_within_the_stated_bound(model):
    cams = pf.sample_cameras(16, 11, model=model, width=64, height=48)
    f64 = pf.perspective_field(pf.stack(cams, like=F64))
    f32 = pf.perspective_field(pf.stack(cams, like=F32))
    assert f32.up.dtype == torch.float32
    valid = f64.valid.numpy()
    np.testing.assert_array_equal(f32.valid.numpy(), valid)
    lat = f64.latitude.numpy()[valid]
    up_error = angle_between(f32.up.double().numpy()[valid], f64.up.numpy()[valid])
    assert (up_error * np.cos(lat)).max() <= F32_UP_COS
    assert np.abs(f32.latitude.double().numpy()[valid] - lat).max() <= F32_LATITUDE
