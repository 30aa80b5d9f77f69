"""Gaussian priors: validation, their gradients, their weight, what they do and do not do."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, perturb_field
from pfields.calibration.plugins import calibration_for
from pfields.calibration.priors import PriorTerm, check_priors, prior_names, prior_values
from pfields.calibration.problem import Problem


def problem_of(model: type[pf.IntrinsicCamera], separate: bool = False, own=()) -> Problem:
    return Problem(model, 80, 60, separate, True, True, 40.0, 30.0, own=own)


def test_names_and_validation() -> None:
    p = problem_of(pf.Pinhole)
    assert prior_names(p) == ("roll", "pitch", "vfov", "focal", "cx", "cy")
    assert prior_names(problem_of(pf.Pinhole, separate=True))[3:5] == ("fx", "fy")
    assert "xi" in prior_names(problem_of(pf.UnifiedSpherical, own=("xi",)))
    terms = check_priors({"cy": (30.0, 6.0), "roll": (0.0, 0.1)}, p)
    assert [t.name for t in terms] == ["roll", "cy"]  # in a fixed order
    assert check_priors(None, p) == ()
    with pytest.raises(pf.InvalidInputError, match="priors names 'xi'"):
        check_priors({"xi": (0.0, 1.0)}, p)
    with pytest.raises(pf.InvalidInputError, match="priors may name"):
        check_priors({"fx": (50.0, 5.0)}, p)  # one focal: the name is "focal"
    with pytest.raises(pf.InvalidInputError, match="sigma must be finite and > 0"):
        check_priors({"cx": (40.0, 0.0)}, p)
    with pytest.raises(pf.InvalidInputError, match="mean must be finite"):
        check_priors({"cx": (math.nan, 1.0)}, p)
    with pytest.raises(pf.InvalidTypeError, match=r"\(mean, sigma\) pair"):
        check_priors({"cx": 40.0}, p)  # type: ignore[dict-item]
    with pytest.raises(pf.InvalidTypeError, match="mapping"):
        check_priors([("cx", (40.0, 1.0))], p)  # type: ignore[arg-type]
    fixed = Problem(pf.Pinhole, 80, 60, False, False, False, 40.0, 30.0)
    with pytest.raises(pf.InvalidInputError, match="does not estimate"):
        check_priors({"cx": (40.0, 5.0)}, fixed)
    cam = pf.Pinhole.from_degrees(40, 30, vfov_deg=60)
    with pytest.raises(pf.InvalidInputError, match="priors names"):
        calibrate(pf.perspective_field(cam), priors={"k1": (0.0, 0.1)})


@pytest.mark.parametrize(
    ("model", "separate", "own"),
    [(pf.Pinhole, False, ()), (pf.Pinhole, True, ()), (pf.UnifiedSpherical, False, ("xi",))],
)
def test_prior_gradients_match_finite_differences(model, separate, own) -> None:
    problem = problem_of(model, separate, own)
    plugin = calibration_for(model)
    names = prior_names(problem)
    terms = tuple(PriorTerm(n, 0.0 if n == "roll" else 0.3, 1.0) for n in names)
    rng = np.random.default_rng(0)
    for pitch in (0.4, 2.0):  # 2.0: beyond π/2 inside the solver (roll flips by π)
        theta = np.concatenate([[0.3, pitch], rng.uniform(3.5, 4.0, 2 if separate else 1)])
        theta = np.concatenate([theta, [41.0, 28.0], [0.4] * len(own)])
        _, grads = prior_values(terms, problem, plugin, theta)
        for k in range(problem.size):
            h = 1e-6 * max(1.0, abs(theta[k]))
            plus, minus = theta.copy(), theta.copy()
            plus[k] += h
            minus[k] -= h
            numeric = (
                prior_values(terms, problem, plugin, plus)[0]
                - prior_values(terms, problem, plugin, minus)[0]
            ) / (2 * h)
            np.testing.assert_allclose(grads[:, k], numeric, rtol=1e-6, atol=1e-7)


def test_prior_values_wrap_angles_and_normalise_pitch() -> None:
    problem = problem_of(pf.Pinhole)
    plugin = calibration_for(pf.Pinhole)
    terms = (PriorTerm("roll", 3.0, 0.1), PriorTerm("pitch", 0.2, 0.1))
    # θ = (roll −3.1, pitch π − 0.3) is roll −3.1 + π = 0.04, pitch 0.3
    values, _ = prior_values(terms, problem, plugin, np.array([-3.1, math.pi - 0.3, 4.0, 40, 30]))
    assert values[0] == pytest.approx(math.remainder(-3.1 + math.pi - 3.0, 2 * math.pi))
    assert values[1] == pytest.approx(0.3 - 0.2)


def test_priors_leave_exact_fields_exact() -> None:
    """On an exact field the residuals carry no noise, so a prior (even a wrong one) has
    ~no weight: the camera comes back exactly."""
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=55, roll_deg=8, pitch_deg=12, cx=30.0)
    res = calibrate(pf.perspective_field(cam), priors={"cx": (40.0, 8.0), "vfov": (1.5, 0.1)})
    assert res.success, res.message
    assert abs(res.camera.cx - cam.cx) < 1e-6
    assert abs(res.camera.pitch - cam.pitch) < 1e-9
    assert res.priors == {"vfov": (1.5, 0.1), "cx": (40.0, 8.0)}


def weak_camera() -> tuple[pf.Pinhole, pf.PerspectiveField]:
    """A narrow view without the horizon: the principal point trades off against roll."""
    cam = pf.Pinhole.from_degrees(120, 90, vfov_deg=35, roll_deg=10, pitch_deg=30, cx=68.0, cy=40.0)
    return cam, perturb_field(pf.perspective_field(cam), 3, sigma_px=3.0)


def test_a_principal_point_prior_helps_where_the_field_is_weak() -> None:
    """A correct prior on the principal point (σ = 0.1 of the size) shrinks its standard
    errors and those of roll, below both the prior's and the field's alone."""
    _cam, field = weak_camera()
    free = calibrate(field)
    prior = {"cx": (60.0, 12.0), "cy": (45.0, 9.0)}  # centred mean, ~1σ from the truth
    res = calibrate(field, priors=prior)
    assert res.success, res.message
    assert res.stderr["cx"] < min(free.stderr["cx"], 12.0)
    assert res.stderr["cy"] < min(free.stderr["cy"], 9.0)
    assert res.stderr["roll"] < free.stderr["roll"]
    # the estimate moves toward the prior mean from the free fit
    assert abs(res.camera.cx - 60.0) < abs(free.camera.cx - 60.0)


def test_the_posterior_is_the_gaussian_combination() -> None:
    """To first order, the prior's effect is the Gaussian product of the free fit's
    estimate and covariance with the prior: ``θ = (Σ⁻¹ + Λ)⁻¹ (Σ⁻¹ θ̂ + Λ μ)``, with the
    prior's precision ``Λ`` in the field's units — the check that ``τ`` weights it right.
    Here on cx alone (a linear function of θ), within 0.25 of the posterior's stderr."""
    _cam, field = weak_camera()
    free = calibrate(field)
    mean, sigma = 56.0, 8.0
    res = calibrate(field, priors={"cx": (mean, sigma)})
    k = free.parameter_names.index("cx")
    theta_free = np.array(
        [
            free.camera.roll,
            free.camera.pitch,
            math.log(free.camera.fx),
            free.camera.cx,
            free.camera.cy,
        ]
    )
    cov = free.covariance
    precision = np.linalg.inv(cov)
    prior = np.zeros_like(precision)
    prior[k, k] = 1 / sigma**2
    mu = theta_free.copy()
    mu[k] = mean
    combined = np.linalg.solve(precision + prior, precision @ theta_free + prior @ mu)
    posterior_sd = math.sqrt(np.linalg.inv(precision + prior)[k, k])
    assert abs(res.camera.cx - combined[k]) < 0.25 * posterior_sd
    assert res.stderr["cx"] == pytest.approx(posterior_sd, rel=0.2)


def test_priors_determine_what_the_field_does_not() -> None:
    """Up vectors alone fix only the vanishing point; priors on focal and principal point
    make the fit determined."""
    cam = pf.Pinhole.from_degrees(80, 60, vfov_deg=60, roll_deg=20, pitch_deg=30, cx=45.0)
    field = perturb_field(pf.perspective_field(cam), 1, sigma_px=2.0, outlier_fraction=0.0)
    assert not calibrate(field, up_weight=1.0).success
    priors = {"focal": (cam.fx, 3.0), "cx": (45.0, 2.0), "cy": (30.0, 2.0)}
    res = calibrate(field, up_weight=1.0, priors=priors)
    assert res.success, res.message
    assert abs(math.degrees(res.camera.roll - cam.roll)) < 2.0
