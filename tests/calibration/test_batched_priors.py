"""calibrate_batch with the priors a model declares (the thin-prism terms)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

import pfields as pf
from pfields.calibration import perturb_field

W, H = 64, 48
OWN = ("k1", "k2", "p1", "p2", "s1", "s3")
#: ThinPrismFisheye's declared spreads
PRIOR = {"k2": 0.02, "p1": 1e-3, "p2": 1e-3, "s1": 1e-3, "s3": 1e-3}


def lens(**kw: float) -> pf.ThinPrismFisheye:
    values = {"k1": 0.04, "k2": 4e-3, "p1": 5e-4, "p2": -4e-4, "s1": 6e-4, "s3": -5e-4}
    values.update(kw)
    return pf.ThinPrismFisheye(W, H, 30.0, 30.0, 32.5, 24.0, roll=0.05, pitch=-0.2, **values)


def batch(fields: list[pf.PerspectiveField]) -> pf.PerspectiveField:
    return pf.PerspectiveField(
        *(np.stack([getattr(f, k) for f in fields]) for k in ("up", "latitude", "valid"))
    )


def test_the_declared_priors_are_in_the_batch_and_leave_clean_fields_exact() -> None:
    cams = [lens(), lens(s1=-8e-4, p2=3e-4)]
    fit = pf.calibrate_batch(batch([pf.perspective_field(c) for c in cams]), "thin_prism_fisheye")
    assert fit.converged.all()
    for k, cam in enumerate(cams):
        for name in OWN:
            assert abs(float(getattr(fit.camera[k], name)) - getattr(cam, name)) < 1e-9
        assert fit.rms[k] < 1e-10


@pytest.mark.slow
def test_the_batch_is_the_map_of_its_stated_prior_weights() -> None:
    """An independent route: scipy's least squares on the field route's residuals
    (``perspective_at``) plus the documented prior rows ``√τ (θ_k − 0)/σ_k``,
    ``τ = Σ r² / (m − P)`` at the start. The maximum-likelihood fit (no prior rows)
    differs by far more than the tolerance, so the priors are really there."""
    truth = lens()
    noisy = perturb_field(
        pf.perspective_field(truth),
        7,
        noise_deg=2.0,
        sigma_px=0,
        outlier_fraction=0,
        white_fraction=1,
    )
    start = pf.stack([lens(k2=0.0, p1=0.0, p2=0.0, s1=0.0, s3=0.0)])
    fit = pf.calibrate_batch(batch([noisy]), "thin_prism_fisheye", initial=start)
    assert fit.converged.all()
    xs, ys = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)  # every pixel: 3072 ≤ 4096
    xy = np.stack([xs.ravel(), ys.ravel()], axis=1)
    obs_up = noisy.up.reshape(-1, 2).astype(float)
    obs_lat = noisy.latitude.ravel().astype(float)

    def camera(t: np.ndarray) -> pf.ThinPrismFisheye:
        f = math.exp(t[2])
        own = dict(zip(OWN, t[5:], strict=True))
        return pf.ThinPrismFisheye(W, H, f, f, t[3], t[4], roll=t[0], pitch=t[1], **own)

    def field_residuals(t: np.ndarray) -> np.ndarray:
        pred = pf.perspective_at(camera(t), xy)
        up = pred.up.astype(float)
        cross = obs_up[:, 0] * up[:, 1] - obs_up[:, 1] * up[:, 0]
        dot = obs_up[:, 0] * up[:, 0] + obs_up[:, 1] * up[:, 1]
        return np.concatenate([np.arctan2(cross, dot), pred.latitude - obs_lat])

    s = start[0]
    t0 = np.array([s.roll, s.pitch, math.log(s.fx), s.cx, s.cy, *(getattr(s, n) for n in OWN)])
    r0 = field_residuals(t0)
    tau = float(r0 @ r0) / (r0.size - t0.size)
    index = [5 + OWN.index(n) for n in PRIOR]
    weight = math.sqrt(tau) / np.array(list(PRIOR.values()))

    def posterior(t: np.ndarray) -> np.ndarray:
        return np.concatenate([field_residuals(t), weight * t[index]])

    tight = {"xtol": 1e-15, "ftol": 1e-15, "gtol": 1e-15}
    map_fit = least_squares(posterior, t0, **tight).x
    ml_fit = least_squares(field_residuals, t0, **tight).x
    got = fit.camera[0]
    for name, k in (("roll", 0), ("pitch", 1), ("cx", 3), ("cy", 4)):
        assert abs(float(getattr(got, name)) - map_fit[k]) < 1e-7
    for name in OWN:
        k = 5 + OWN.index(name)
        assert abs(float(getattr(got, name)) - map_fit[k]) < 2e-8
    pulled = max(abs(map_fit[k] - ml_fit[k]) for k in index)
    assert pulled > 1e-5  # 500× the tolerance: the priors pull


def test_the_priors_on_torch_equal_numpy_and_differentiate() -> None:
    torch = pytest.importorskip("torch")
    cams = [lens(), lens(s1=-8e-4)]
    noisy = [
        perturb_field(
            pf.perspective_field(c),
            i,
            noise_deg=2.0,
            sigma_px=0,
            outlier_fraction=0,
            white_fraction=1,
        )
        for i, c in enumerate(cams)
    ]
    host = pf.calibrate_batch(batch(noisy), "thin_prism_fisheye")
    up = torch.tensor(np.stack([f.up for f in noisy]), dtype=torch.float64, requires_grad=True)
    lat = torch.tensor(np.stack([f.latitude for f in noisy]), dtype=torch.float64)
    lat.requires_grad_(True)
    valid = torch.tensor(np.stack([f.valid for f in noisy]))
    fit = pf.calibrate_batch(pf.PerspectiveField(up, lat, valid), "thin_prism_fisheye")
    assert fit.converged.all()
    for name in OWN:
        got = getattr(fit.camera, name).detach().numpy()
        np.testing.assert_allclose(got, np.asarray(getattr(host.camera, name)), atol=1e-10)
    fit.camera.s1.sum().backward()
    assert float(lat.grad.abs().sum()) > 0
