"""The distortion models on the generic route: equal to the NumPy fast paths, differentiable.

Random lenses of the four distortion models (tangential and thin-prism terms included,
coefficients up to 3× their typical range); points from the principal point to beyond
the fold. A batch (NumPy and torch float64) projects and unprojects as each plain camera
does on the NumPy fast path — which drops converged pixels, starts from a table of the
radial inverse for large arrays and runs the 1-D inverse for a radial lens — with the
same validity; gradients through the undistortion (its final attached Newton step) equal
central differences, also for a coefficient that is zero; float32 batches stay within
their stated bound of the float64 field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import MODELS

torch = pytest.importorskip("torch")

DISTORTION_MODELS = (
    "brown_conrady",
    "kannala_brandt",
    "thin_prism_fisheye",
    "rad_tan_thin_prism_fisheye",
)
DIRECTIONAL = ("p1", "p2", "s1", "s2", "s3", "s4")
#: float32 batch fields against the float64 NumPy field (rad), 320×240 OPENCV-like lenses.
FLOAT32_BOUND = 5e-5


def random_lenses(
    model: str, n: int, seed: int, *, tangential: bool = True, spread: float = 2.0
) -> list[pf.Camera]:
    """``n`` lenses of ``model``, coefficients up to ``spread`` times their typical range."""
    rng = np.random.default_rng(seed)
    cls = MODELS[model]
    out = []
    for _ in range(n):
        values = {}
        for p in cls.parameters:
            if p.name in DIRECTIONAL and not tangential:
                continue
            low, high = p.typical
            span = spread * max(abs(low), abs(high))
            values[p.name] = float(rng.uniform(-span, span))
        f = float(rng.uniform(150, 600))
        out.append(cls(320, 240, f, f * rng.uniform(0.9, 1.1), 160.0, 120.0, **values))
    return out


def pixels(cam: pf.Camera, n: int, seed: int) -> np.ndarray:
    """Pixels from the principal point to twice the image's half-diagonal (log-uniform)."""
    rng = np.random.default_rng(seed)
    top = math.hypot(cam.width, cam.height)
    d = np.exp(rng.uniform(math.log(1e-2), math.log(top), n))
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([cam.cx + d * np.cos(phi), cam.cy + d * np.sin(phi)], -1)


@pytest.mark.parametrize("model", DISTORTION_MODELS)
@pytest.mark.parametrize("tangential", [True, False])
@pytest.mark.parametrize("like", ["numpy", "torch"])
def test_batches_equal_the_fast_paths_beyond_the_fold(model, tangential, like):
    cams = random_lenses(model, 4, seed=11, tangential=tangential)
    batch = pf.stack(cams, like=None if like == "numpy" else torch.empty(0, dtype=torch.float64))
    xy = np.stack([pixels(c, 5000, seed=i) for i, c in enumerate(cams)])  # ≥ the table's size
    rays, valid = batch.unproject(xy if like == "numpy" else torch.as_tensor(xy))
    rays, valid = np.asarray(rays), np.asarray(valid)
    for i, cam in enumerate(cams):
        want, want_valid = cam.unproject(xy[i])
        assert want_valid.any()
        np.testing.assert_array_equal(valid[i], want_valid)
        np.testing.assert_allclose(rays[i][want_valid], want[want_valid], atol=1e-10)
    s = np.where(valid[..., None], rays, [0.3, -0.2, 1.0])
    got, got_valid = batch.project(s if like == "numpy" else torch.as_tensor(s))
    got, got_valid = np.asarray(got), np.asarray(got_valid)
    for i, cam in enumerate(cams):
        want, want_valid = cam.project(s[i])
        np.testing.assert_array_equal(got_valid[i], want_valid)
        scale = np.maximum(1.0, np.abs(want[want_valid]))
        assert (np.abs(got[i][want_valid] - want[want_valid]) <= 1e-9 * scale).all()


@pytest.mark.parametrize("model", DISTORTION_MODELS)
def test_unprojection_gradients_are_the_implicit_derivative(model):
    cam = random_lenses(model, 1, seed=3)[0]
    xy = torch.as_tensor(pixels(cam, 40, seed=5))
    _, valid = cam.unproject(xy.numpy())
    keep = torch.as_tensor(valid)
    names = ["fx", "cx", "k1"] + (["p1", "s2"] if "p1" in cam._parameters() else [])

    def rays_of(*values):
        c = cam.replace(**dict(zip(names, values, strict=True)))
        rays, ok = c.unproject(xy)
        assert bool(ok[keep].all())
        return rays[keep]

    inputs = tuple(
        torch.tensor(float(getattr(cam, n)), dtype=torch.float64, requires_grad=True) for n in names
    )
    assert torch.autograd.gradcheck(rays_of, inputs, eps=1e-7, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize(
    "model", ["brown_conrady", "thin_prism_fisheye", "rad_tan_thin_prism_fisheye"]
)
def test_a_zero_coefficient_has_its_gradient(model):
    """p1 = 0 as a tensor that records gradients is a term of the map (not skipped)."""
    cam = random_lenses(model, 1, seed=8, tangential=False)[0]
    assert cam.p1 == 0.0
    p1 = torch.tensor(0.0, dtype=torch.float64, requires_grad=True)
    field = pf.perspective_field(cam.replace(p1=p1))
    valid = field.valid.numpy()
    weights = np.random.default_rng(0).normal(size=valid.shape)
    (field.latitude[field.valid] * torch.as_tensor(weights)[field.valid]).sum().backward()
    h = 1e-6

    def loss(v):
        f = pf.perspective_field(cam.replace(p1=v))
        assert f.valid[valid].all()
        return float((f.latitude[valid] * weights[valid]).sum())

    fd = (loss(h) - loss(-h)) / (2 * h)
    assert abs(fd) > 1e-3
    assert math.isclose(float(p1.grad), fd, rel_tol=1e-5)


def test_float32_batches_are_within_their_bound():
    rng = np.random.default_rng(0)
    cams = []
    for _ in range(4):
        f = float(rng.uniform(200, 400))
        values = {
            "k1": rng.uniform(-0.3, 0.1),
            "k2": rng.uniform(-0.03, 0.06),
            "p1": rng.uniform(-2e-3, 2e-3),
            "p2": rng.uniform(-2e-3, 2e-3),
        }
        cams.append(
            pf.BrownConrady(
                320,
                240,
                f,
                f,
                160.0,
                120.0,
                **values,
                roll=rng.uniform(-0.3, 0.3),
                pitch=rng.uniform(-0.5, 0.5),
            )
        )
    field = pf.perspective_field(pf.stack(cams, like=torch.empty(0, dtype=torch.float32)))
    assert field.up.dtype == torch.float32
    for i, cam in enumerate(cams):
        want = pf.perspective_field(cam)
        valid = field.valid[i].numpy()
        np.testing.assert_array_equal(valid, want.valid)
        up = field.up[i].double().numpy()[valid]
        cross = up[:, 0] * want.up[valid][:, 1] - up[:, 1] * want.up[valid][:, 0]
        angle = np.abs(np.arctan2(cross, (up * want.up[valid]).sum(-1)))
        assert angle.max() <= FLOAT32_BOUND
        assert (
            np.abs(field.latitude[i].double().numpy()[valid] - want.latitude[valid]).max()
            <= FLOAT32_BOUND
        )


def test_float32_batches_converge_to_rounding_where_the_map_is_nearly_stationary():
    """A lens whose radial map ``u P(u²)`` nearly stops growing inside the image (slope 0.05
    at ``u ≈ 1.5``, no fold): the field turns by radians per pixel there, so a float32
    inversion stopped at its 64-ulp tolerance (1e-4 px) gave up vectors 1.7e-4 rad off
    (``examples/gpu_targets.py --model brown_conrady``); one more Newton step from the
    last residual and Jacobian takes it to rounding (measured 5.6e-6 rad)."""
    cam = pf.BrownConrady(
        32, 32, 21.195124678400134, 21.195124678400134, 16.0, 16.0,
        k1=-0.270513426950185, k2=0.022774051931853993, p1=-0.0012327314074589814,
        p2=4.859647848360141e-05, k3=0.00442331572233684, k4=-0.013391969132934146,
        k5=-0.0020997414000482606, k6=0.0031596478847815343, s1=-0.0003979520380387689,
        s2=-0.0009995566005794037, s3=0.0005802556053204047, s4=-0.0004074880899213142,
        roll=-0.1827188704892322, pitch=0.71947220936794,
    )  # fmt: skip
    u = np.linspace(0.0, 3.0, 3001)
    rd = u * np.polyval([cam.k3, cam.k2, cam.k1, 1.0], u * u)
    rd /= np.polyval([cam.k6, cam.k5, cam.k4, 1.0], u * u)
    slope = np.gradient(rd, u)
    assert (slope > 0).all() and slope.min() < 0.06  # monotone, nearly stationary
    want = pf.perspective_field(cam)
    field = pf.perspective_field(pf.stack([cam], like=torch.empty(0, dtype=torch.float32)))
    valid = field.valid[0].numpy()
    np.testing.assert_array_equal(valid, want.valid)
    ok = valid & (np.abs(want.latitude) < math.radians(80))
    up = field.up[0].double().numpy()[ok]
    cross = up[:, 0] * want.up[ok][:, 1] - up[:, 1] * want.up[ok][:, 0]
    assert np.abs(np.arctan2(cross, (up * want.up[ok]).sum(-1))).max() <= 2e-5
