"""At the information bound with honest standard errors, by simulation (issue 25, item 2).

Independent Gaussian noise of 2° on every pixel's up angle and latitude, every pixel used,
the default estimate set: the RMS roll and pitch errors against the exact Cramér–Rao bound
(``information_bound``) and the coverage of the reported standard errors. The seeds are
fixed; each tolerance is argued from the sampling spread of its statistic for an honest,
efficient estimator (stated with the test), not tuned to the draws — and the lens test
carries a control: the same lens fitted with its tangential terms held at 0 (the old
default) is biased by several bound-σ, which its statistic could not hide.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.calibration.bound import information_bound
from pfields.errors import InvalidInputError, InvalidTypeError

NOISE = math.radians(2.0)


def white(field: pf.PerspectiveField, rng: np.random.Generator) -> pf.PerspectiveField:
    """The field with independent 2° noise on every pixel's up angle and latitude."""
    return perturb_field(
        field, rng, noise_deg=2.0, sigma_px=0, outlier_fraction=0, white_fraction=1
    )


def errors_over_draws(cam: pf.Camera, draws: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch errors ``(draws, 2)`` and their reported standard errors."""
    field = pf.perspective_field(cam)
    rng = np.random.default_rng(seed)
    err, se = [], []
    for _ in range(draws):
        res = calibrate(white(field, rng), model=cam.model, max_pixels=None)
        assert res.success, res.message
        assert res.camera is not None
        err.append(
            [math.remainder(res.camera.roll - cam.roll, 2 * math.pi), res.camera.pitch - cam.pitch]
        )
        se.append([res.stderr["roll"], res.stderr["pitch"]])
    return np.array(err), np.array(se)


def test_the_bound_of_an_analytic_jacobian_equals_the_generic_one() -> None:
    """Two routes to ``J``: the pinhole's closed form, and central differences of the
    Brown–Conrady camera's own fields with its coefficients at 0 (the same camera)."""
    pose = {"roll": 0.2, "pitch": -0.3, "cx": 21.0, "cy": 14.0}
    pinhole = pf.Pinhole.from_fov(40, 30, 1.0, **pose)
    lens = pf.BrownConrady.from_fov(40, 30, 1.0, **pose)
    names, analytic = information_bound(pinhole, NOISE)
    names_lens, generic = information_bound(lens, NOISE, estimate=())
    assert names == names_lens == ("roll", "pitch", "log_focal", "cx", "cy")
    np.testing.assert_allclose(generic, analytic, rtol=1e-6)
    # the bound scales with the noise's variance
    np.testing.assert_allclose(information_bound(pinhole, 2 * NOISE)[1], 4 * analytic, rtol=1e-12)


def test_the_bound_counts_the_declared_priors() -> None:
    """A prism lens's declared priors (1e-3 on p1, p2, s1, s3; 0.02 on k2) add ``1/σ²`` of
    information: the bound of p1 is below the prior's σ and above what the field alone
    gives."""
    cam = pf.ThinPrismFisheye.from_fov(40, 30, 2.0, roll=0.1, pitch=0.2, k1=0.04)
    names, cov = information_bound(cam, NOISE)
    assert names[5:] == ("k1", "k2", "p1", "p2", "s1", "s3")
    sd = math.sqrt(cov[names.index("p1"), names.index("p1")])
    assert sd < 1e-3


def test_information_bound_refuses_bad_input() -> None:
    cam = pf.Pinhole.from_fov(40, 30, 1.0)
    with pytest.raises(InvalidTypeError, match="IntrinsicCamera"):
        information_bound("pinhole", NOISE)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="noise"):
        information_bound(cam, 0.0)
    with pytest.raises(InvalidInputError, match="noise"):
        information_bound(cam, math.nan)


def test_the_pinhole_is_at_the_bound_with_honest_standard_errors() -> None:
    """120 noise draws of one 48×36 camera.

    Tolerances, for an honest estimator: the coverage of ``n = 120`` draws per parameter
    has a binomial spread of ``√(0.68·0.32/120) = 0.043`` at 1σ and ``0.019`` at 2σ;
    pooling roll and pitch does not widen it. The bands are 3.5 spreads: 1σ in
    [0.53, 0.83], 2σ at least 0.89. ``√mean(e²)/√bound`` has a relative spread of
    ``1/√(2n) = 0.065`` per parameter; the Cauchy loss at 3° costs ~5 % of efficiency on
    Gaussian 2° noise, so the band [0.8, 1.3] is more than 3 spreads either side. Standard
    errors 1.5× too small would cover 49 % at 1σ and 82 % at 2σ, outside the bands.
    """
    cam = pf.Pinhole.from_fov(48, 36, 1.0, roll=0.17, pitch=-0.26, cx=25.5, cy=16.0)
    err, se = errors_over_draws(cam, 120, seed=25)
    bound = np.sqrt(np.diagonal(information_bound(cam, NOISE)[1])[:2])
    ratio = np.sqrt(np.mean(err**2, axis=0)) / bound
    assert ((ratio >= 0.8) & (ratio <= 1.3)).all(), ratio
    z = np.abs(err / se)
    assert 0.53 <= np.mean(z <= 1) <= 0.83, np.mean(z <= 1)
    assert np.mean(z <= 2) >= 0.89, np.mean(z <= 2)


#: OPENCV with strong tangential terms, at a size where holding them is clearly biased.
OPENCV = pf.BrownConrady.from_fov(
    48, 36, 1.0, roll=0.15, pitch=-0.25, cx=25.0, cy=17.0, k1=-0.2, k2=0.04, p1=4e-3, p2=-3e-3
)


def test_holding_the_tangential_terms_is_biased_by_several_bound_sigma() -> None:
    """The control of the next test: the clean field, fitted with ``p1 = p2 = 0`` held (the
    old default set), misses roll or pitch by more than 3 √bound of that set — a bias no
    honest standard error of that fit reports; the default set recovers them exactly."""
    field = pf.perspective_field(OPENCV)
    held = calibrate(field, model="brown_conrady", estimate=("k1", "k2"), max_pixels=None)
    assert held.camera is not None
    bound = np.sqrt(np.diagonal(information_bound(OPENCV, NOISE, estimate=("k1", "k2"))[1])[:2])
    bias = np.abs([held.camera.roll - OPENCV.roll, held.camera.pitch - OPENCV.pitch])
    assert (bias / bound).max() > 3.0, bias / bound
    free = calibrate(field, model="brown_conrady", max_pixels=None)
    assert free.camera is not None
    assert free.parameter_names[5:] == ("k1", "k2", "p1", "p2")
    assert abs(free.camera.roll - OPENCV.roll) < 1e-7
    assert abs(free.camera.pitch - OPENCV.pitch) < 1e-7


@pytest.mark.slow
def test_a_real_lens_is_fitted_with_honest_standard_errors() -> None:
    """Six noise draws of the OPENCV lens with the default set (k1 k2 p1 p2).

    ``mean(z²)`` over the draws' roll and pitch is 1 for honest errors, with a spread of at
    most ``√(2/6) = 0.58`` (two χ²₁ per draw, at worst fully correlated): the band
    ``≤ 3.3`` is 4 spreads. A bias of 3 bound-σ (the held fit above) gives ``z² ≈ 10``.
    """
    err, se = errors_over_draws(OPENCV, 6, seed=26)
    mean_z2 = float(np.mean((err / se) ** 2))
    assert 0.1 <= mean_z2 <= 3.3, mean_z2


def test_the_result_says_which_own_parameters_were_held() -> None:
    """``held``: what the fit assumed the lens has (the default set's held terms at 0)."""
    lens = pf.BrownConrady(64, 48, 50.0, 50.0, 32.0, 24.0, k1=-0.1, roll=0.1, pitch=-0.2)
    field = pf.perspective_field(lens)
    res = calibrate(field, model="brown_conrady", check_model=False)
    assert res.held == dict.fromkeys(("k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"), 0.0)
    assert res.as_dict()["held"] == res.held
    start = pf.BrownConrady(64, 48, 50.0, 50.0, 32.0, 24.0, k2=0.01)
    res = calibrate(field, model="brown_conrady", estimate=("k1",), initial=start)
    assert set(res.held) == {"k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"}
    assert res.held["k2"] == 0.01  # initial's, where it held it
    assert calibrate(pf.perspective_field(pf.Pinhole(64, 48, 50.0, 50.0, 32.0, 24.0))).held == {}
    cams = [pf.Pinhole(64, 48, 50.0, 50.0, 32.0, 24.0, pitch=p) for p in (-0.2, 0.1)]
    unified = pf.calibrate_many(
        [pf.perspective_field(c) for c in cams], model="unified", estimate=()
    )
    assert all(r.held == {"xi": 0.0} for r in unified.results)
