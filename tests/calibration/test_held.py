"""The held parameters' widening: the sensitivity against refits, the spreads, the options.

``result.held_sensitivity`` (``S = −H⁻¹ JᵀW J_h`` at the optimum) is checked against central
differences of the whole fit: refits with the held value moved by ``±δ`` (``initial=``
holds it there), on clean and on noisy fields, through the closed-form distortion columns
(Brown–Conrady), the generic implicit route (Kannala–Brandt) and an analytic plugin
(unified); and against a lens that has the held term (the estimate is biased by
``−S δ``). The coverage it buys is the bound benchmark's (docs/calibration.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import calibrate, held, perturb_field, prepare
from pfields.calibration.held import held_columns, typical_spread
from pfields.calibration.problem import Problem
from pfields.calibration.report import report
from pfields.errors import InvalidInputError, InvalidTypeError

from .conftest import setup_of

SIZE = (160, 120)


def lens(model: str, vfov: float, **own: float) -> pf.IntrinsicCamera:
    """A camera of ``model`` off the centre, rolled and pitched."""
    cls = pf.cameras.MODELS[model]
    return cls.from_fov(*SIZE, vfov, roll=0.2, pitch=-0.3, cx=83.0, cy=58.0, **own)  # type: ignore[attr-defined,no-any-return]


def moved(camera: pf.IntrinsicCamera, name: str, value: float) -> pf.IntrinsicCamera:
    """``camera`` with one own parameter changed."""
    changes: dict[str, Any] = {name: value}
    return camera.replace(**changes)


def values(res: pf.calibration.CalibrationResult) -> np.ndarray:
    """The estimate in the units of ``parameter_names`` (log focal)."""
    cam = res.camera
    assert cam is not None
    out = []
    for name in res.parameter_names:
        if name == "log_focal":
            out.append(math.log(cam.fy))  # type: ignore[attr-defined]
        else:
            out.append(float(getattr(cam, name)))
    return np.array(out)


BROWN = lens("brown_conrady", 1.0, k1=-0.2, k2=0.04, p1=1e-3, p2=-8e-4)
KANNALA = lens("kannala_brandt", 2.4, k1=0.04)
UNIFIED = lens("unified", 2.0, xi=0.6)

#: (camera, estimate, the held parameters to move, step δ of each)
CASES = [
    pytest.param(BROWN, None, {"k3": 1e-3, "k4": 4e-3, "s1": 1e-4, "s3": 1e-4}, id="brown"),
    pytest.param(KANNALA, None, {"k2": 1e-4, "k4": 2e-5}, id="kannala"),
    pytest.param(UNIFIED, (), {"xi": 1e-3}, id="unified-xi-held"),
]


def field_of(camera: pf.IntrinsicCamera, noisy: bool) -> pf.PerspectiveField:
    clean = pf.perspective_field(camera)
    if not noisy:
        return clean
    rng = np.random.default_rng(3)
    return perturb_field(clean, rng, noise_deg=2.0, sigma_px=0, outlier_fraction=0.02)


@pytest.mark.parametrize("noisy", [False, True], ids=["clean", "noisy"])
@pytest.mark.parametrize(("camera", "estimate", "steps"), CASES)
def test_sensitivity_is_the_refits_derivative(
    camera: pf.IntrinsicCamera,
    estimate: tuple[str, ...] | None,
    steps: dict[str, float],
    noisy: bool,
) -> None:
    field = field_of(camera, noisy)
    res = calibrate(field, camera.model, estimate=estimate, initial=camera)
    assert res.success, res.message
    assert set(steps) <= set(res.held_spread)
    s = res.held_sensitivity
    assert s.shape == (len(res.parameter_names), len(res.held_spread))
    plain = np.sqrt(np.diagonal(res.covariance - res.held_covariance))
    for j, (name, tau) in enumerate(res.held_spread.items()):
        if name not in steps:
            continue
        d = steps[name]
        refits = []
        for sign in (1, -1):
            start = moved(camera, name, res.held[name] + sign * d)
            refit = calibrate(field, camera.model, estimate=estimate, initial=start)
            assert refit.success
            assert refit.held[name] == pytest.approx(res.held[name] + sign * d)
            refits.append(values(refit))
        fd = (refits[0] - refits[1]) / (2 * d)
        scale = np.abs(s[:, j]).max()
        assert scale > 0
        if not noisy:
            # second-order terms cancel; third-order ones and the solver's tolerance remain
            np.testing.assert_allclose(s[:, j], fd, rtol=0, atol=2e-3 * scale, err_msg=name)
        else:
            # S is the Gauss–Newton sensitivity, the expected one: this field's refits also
            # move by the zero-mean Σ ψ ∂²r/∂θ∂h term (2° noise), which changes the widened
            # standard errors by less than 10 %
            ours = np.hypot(plain, tau * s[:, j])
            theirs = np.hypot(plain, tau * fd)
            np.testing.assert_allclose(ours, theirs, rtol=0.1, err_msg=name)


def test_a_lens_with_the_held_term_biases_by_minus_s_delta() -> None:
    # the field of a lens with k3 = δ, fitted with k3 held at 0: θ̂ − θ ≈ −S δ
    res = calibrate(pf.perspective_field(BROWN), BROWN.model, initial=BROWN)
    k = list(res.held_spread).index("k3")
    delta = 1e-4  # one-sided: first order, the error O(δ) (1 % of the largest entry here)
    biased = calibrate(pf.perspective_field(moved(BROWN, "k3", delta)), BROWN.model, initial=BROWN)
    bias = values(biased) - values(res)
    expected = -res.held_sensitivity[:, k] * delta
    np.testing.assert_allclose(bias, expected, rtol=0, atol=0.02 * np.abs(expected).max())


def test_held_spread_none_is_the_plain_covariance_and_the_widening_its_difference() -> None:
    field = field_of(BROWN, noisy=True)
    plain = calibrate(field, BROWN.model, held_spread=None)
    wide = calibrate(field, BROWN.model)
    assert plain.held_spread == {}
    assert plain.held_offset == {}
    assert plain.held_sensitivity.shape == (9, 0)
    np.testing.assert_array_equal(plain.held_covariance, np.zeros((9, 9)))
    # the same fit: the plain covariance is the widened one less its held share
    np.testing.assert_array_equal(values(plain), values(wide))
    np.testing.assert_allclose(
        wide.covariance - wide.held_covariance, plain.covariance, rtol=1e-12, atol=0
    )
    assert (np.linalg.eigvalsh(wide.covariance) > 0).all()
    # the default spreads: every held Brown–Conrady term has a typical range
    assert set(wide.held_spread) == set(wide.held) == set(wide.held_offset)
    assert set(wide.held) == {"k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"}
    # k1, k2 absorb most of k3, k4: the residuals reveal part of them, so the widening is
    # a part of the prior's S diag(τ²) Sᵀ, and k1's standard error grows most
    tau = np.array(list(wide.held_spread.values()))
    s = wide.held_sensitivity
    prior = (s * tau**2) @ s.T
    k = wide.parameter_names.index("k1")
    assert 0.1 * prior[k, k] < wide.held_covariance[k, k] < prior[k, k]
    assert wide.stderr["k1"] > 2 * plain.stderr["k1"]
    # an explicit mapping: only what it names, by its spread; 0 means known; S is the same
    one = calibrate(field, BROWN.model, held_spread={"k3": 0.01, "k4": 0.0})
    assert one.held_spread == {"k3": 0.01}
    assert set(one.held_offset) == {"k3"}
    column = s[:, list(wide.held_spread).index("k3")]
    np.testing.assert_allclose(one.held_sensitivity[:, 0], column, rtol=1e-9, atol=0)
    assert one.stderr["k1"] < wide.stderr["k1"]


PRISM = lens("thin_prism_fisheye", 2.4, k1=0.04, p1=5e-4, p2=-4e-4, s1=6e-4, s3=-5e-4)


@pytest.mark.parametrize("k3", [0.0, 3e-3], ids=["held-right", "held-wrong"])
def test_the_widening_is_the_posterior_of_the_fit_that_estimates_the_held_terms(
    k3: float,
) -> None:
    # An independent route: the fit with the held terms estimated too, under priors of
    # their spreads τ, is the posterior of the estimate given the residuals. Its estimate is
    # θ̂ + S m (m = held_offset, what the residuals reveal) and its covariance the
    # held-fixed fit's Σ' + S M Sᵀ; the reported covariance adds the bias S m mᵀ Sᵀ.
    camera = moved(PRISM, "k3", k3)
    rng = np.random.default_rng(1)
    field = perturb_field(
        pf.perspective_field(camera),
        rng,
        noise_deg=2.0,
        sigma_px=0,
        outlier_fraction=0,
        white_fraction=1,
    )
    res = calibrate(field, camera.model, loss="linear")
    assert res.success, res.message
    assert set(res.held_spread) == {"k3", "k4", "s2", "s4"}
    names = res.parameter_names
    own = names[5:] + tuple(res.held_spread)
    priors = {k: (res.held[k], tau) for k, tau in res.held_spread.items()}
    ext = calibrate(
        field, camera.model, loss="linear", estimate=own, priors=priors, held_spread=None
    )
    assert ext.success, ext.message
    index = [ext.parameter_names.index(n) for n in names]
    se_ext = np.sqrt(np.diagonal(ext.covariance))
    m = np.array([res.held_offset[k] for k in res.held_spread])
    corrected = values(res) + res.held_sensitivity @ m
    np.testing.assert_allclose(
        (corrected - values(ext)[index]) / se_ext[index], 0.0, rtol=0, atol=0.1
    )
    for name in res.held_spread:
        i = ext.parameter_names.index(name)
        truth = k3 if name == "k3" else 0.0
        fitted = float(getattr(ext.camera, name))
        assert abs(res.held_offset[name] - fitted) < 0.1 * se_ext[i], name
        assert abs(fitted - truth) < 3 * se_ext[i], name
    bias = res.held_sensitivity @ np.outer(m, m) @ res.held_sensitivity.T
    posterior = np.diagonal(res.covariance - bias)[:5]
    np.testing.assert_allclose(posterior, np.diagonal(ext.covariance)[index][:5], rtol=0.05)
    # the plain sandwich is smaller, and on the wrong lens the old widening S diag(τ²) Sᵀ
    # (with the misfit also in the sandwich) is wider than the posterior
    plain = np.diagonal(res.covariance - res.held_covariance)
    assert (plain[:5] < np.diagonal(res.covariance)[:5]).all()
    if k3:
        # the residuals reveal k3: its posterior offset is off 0 by more than its spread
        assert res.held_offset["k3"] > 0.25 * res.held_spread["k3"]


@pytest.mark.parametrize(("camera", "absorbed"), [(BROWN, 1), (PRISM, 0)], ids=["brown", "prism"])
def test_an_exact_field_rules_the_held_offsets_out(
    camera: pf.IntrinsicCamera, absorbed: int
) -> None:
    # exact residuals reveal that every held term the field sees at all is at its held
    # value: the posterior offset is ~0 and so is the widening (the sandwich is ~0 too) —
    # but for a combination of held terms that the estimated ones absorb exactly, which no
    # field tells from 0 (Brown–Conrady's k4 column at k4 = 0 is in those of the focal,
    # k1, k2 and the held k3): it keeps its prior, S τ b bᵀ τ Sᵀ, b its direction in units
    # of τ, found here independently as the null space of the extended Jacobian
    field = pf.perspective_field(camera)
    res = calibrate(field, camera.model)
    assert res.success, res.message
    assert set(res.held_offset) == set(res.held_spread)
    assert res.held_spread
    tau = np.array(list(res.held_spread.values()))
    m = np.array(list(res.held_offset.values()))
    assert (np.abs(m) < 1e-6 * tau).all()
    setup = setup_of(field, camera.model)
    _, fitted = prepare.solve_image(setup, prepare.best_starts(setup))
    assert fitted is not None
    columns = held_columns(fitted.fit, fitted.theta, tuple(res.held_spread))
    p = columns.jacobian.shape[1]
    both = np.concatenate([columns.jacobian, columns.held * tau], axis=1)
    _, sv, vt = np.linalg.svd(np.sqrt(columns.curvature)[:, None] * both, full_matrices=False)
    null = vt[sv < 1e-9 * sv[0], p:]  # the held offsets that the estimated terms absorb
    assert len(null) == absorbed
    basis = np.linalg.qr(null.T)[0]
    s_tau = res.held_sensitivity * tau
    kept = s_tau @ basis @ basis.T @ s_tau.T
    prior = np.diagonal(s_tau @ s_tau.T)
    assert np.isfinite(res.covariance).all()
    np.testing.assert_allclose(
        np.diagonal(res.held_covariance), np.diagonal(kept), rtol=0, atol=1e-6 * prior.max()
    )
    assert (np.abs(np.diagonal(res.held_covariance - kept)) <= 1e-6 * prior).all()
    if absorbed:
        # k1 keeps most of its prior widening (0.98 of it)
        assert (np.diagonal(kept) > 0.5 * prior).any()


def test_typical_spread_is_the_rms_offset_over_the_typical_range_or_the_prior() -> None:
    cls = pf.cameras.MODELS["thin_prism_fisheye"]
    problem = Problem.of(
        cls,  # type: ignore[arg-type]
        *SIZE,
        separate_focals=False,
        estimate_principal_point=True,
        cx=80.0,
        cy=60.0,
        own=("k1",),
        fixed={"k2": 0.005, "k3": 0.0, "k4": 0.0, "p1": 0.0, "p2": 0.0}
        | {"s1": 0.0, "s2": 0.0, "s3": 0.0, "s4": 0.0},
    )
    for name in [n for n in ("k2", "k3", "s2") if problem.parameter(n).prior is None]:
        low, high = problem.parameter(name).typical
        grid = np.linspace(low, high, 200001)  # uniform over the range: the mean square
        expected = math.sqrt(float(np.mean((grid - problem.fixed[name]) ** 2)))
        assert typical_spread(problem, name) == pytest.approx(expected, rel=1e-4)
    # a parameter with a declared prior: the prior's sigma, the spread of real lenses
    assert problem.parameter("p1").prior == 1e-3
    assert typical_spread(problem, "p1") == 1e-3
    # the Kannala–Brandt k2 (no prior), held off its range's centre
    kb = Problem.of(
        pf.cameras.MODELS["kannala_brandt"],  # type: ignore[arg-type]
        *SIZE,
        separate_focals=False,
        estimate_principal_point=True,
        cx=80.0,
        cy=60.0,
        own=("k1",),
        fixed={"k2": 0.005, "k3": 0.0, "k4": 0.0},
    )
    grid = np.linspace(-0.02, 0.02, 200001)
    assert kb.parameter("k2").typical == (-0.02, 0.02)
    expected = math.sqrt(float(np.mean((grid - 0.005) ** 2)))
    assert typical_spread(kb, "k2") == pytest.approx(expected, rel=1e-4)


def test_whitened_fits_widen_too() -> None:
    # smooth noise, which GLS whitens: the sensitivity of the whitened fit
    field = perturb_field(pf.perspective_field(BROWN), np.random.default_rng(5), noise_deg=2.0)
    res = calibrate(field, BROWN.model, whiten=True)
    plain = calibrate(field, BROWN.model, whiten=True, held_spread=None)
    assert "whitened" in res.message
    np.testing.assert_array_equal(values(res), values(plain))
    np.testing.assert_allclose(
        res.covariance - res.held_covariance, plain.covariance, rtol=1e-12, atol=0
    )
    assert np.isfinite(res.held_covariance).all()
    assert res.held_covariance[5, 5] > 0


def test_models_holding_nothing_do_not_widen() -> None:
    cam = pf.Pinhole.from_fov(*SIZE, 1.0, roll=0.1)
    res = calibrate(pf.perspective_field(cam))
    assert res.held == {}
    assert res.held_spread == {}
    np.testing.assert_array_equal(res.held_covariance, np.zeros((5, 5)))
    out = report(res)
    assert out["assumed"] == ""
    assert set(out["widening"].values()) == {1.0}


def test_report_says_what_was_assumed_and_how_much_it_widens() -> None:
    field = field_of(BROWN, noisy=True)
    res = calibrate(field, BROWN.model)
    out = report(res)
    assert out["held"] == res.held
    assert out["held_spread"] == res.held_spread
    assert "the fit assumed k3 = 0" in out["assumed"]
    assert "widens the standard errors" in (out["assumed"])
    plain = res.covariance - res.held_covariance
    k = res.parameter_names.index("k1")
    assert out["widening"]["k1"] == pytest.approx(
        math.sqrt(res.covariance[k, k] / plain[k, k]), rel=1e-12
    )
    assert set(out["widening"]) == {"roll_deg", "pitch_deg", "focal", "cx", "cy"} | {
        "k1",
        "k2",
        "p1",
        "p2",
    }
    # the held terms widen k1, k2 most; the others change little (the noise part of the
    # widened covariance is the sandwich with the held columns' best fit taken out)
    assert out["widening"]["k1"] > 2
    assert all(0.8 < f < 100 for f in out["widening"].values())
    none = report(calibrate(field, BROWN.model, held_spread=None))
    assert none["assumed"].endswith("the standard errors take these values as exact")


@pytest.mark.parametrize(
    ("value", "error", "words"),
    [
        ("wide", InvalidInputError, '"typical", None or a mapping'),
        (1.0, InvalidTypeError, "mapping of names"),
        ({"k9": 0.1}, InvalidInputError, "does not have"),
        ({"k3": -0.1}, InvalidInputError, "finite spread >= 0"),
        ({"k3": math.nan}, InvalidInputError, "finite spread >= 0"),
        ({"k3": "0.1"}, InvalidTypeError, "must be a number"),
    ],
)
def test_bad_held_spread(value: object, error: type[Exception], words: str) -> None:
    field = pf.perspective_field(BROWN)
    with pytest.raises(error, match=words) as info:
        calibrate(field, BROWN.model, held_spread=value)  # type: ignore[arg-type]
    assert "held_spread" in str(info.value)


def test_calibrate_many_widens_through_the_joint_sensitivity() -> None:
    rng = np.random.default_rng(7)
    cams = [
        pf.BrownConrady.from_fov(
            *SIZE, 1.0, roll=r, pitch=p, cx=83.0, cy=58.0, k1=-0.2, k2=0.04, p1=1e-3, p2=-8e-4
        )
        for r, p in [(0.2, -0.3), (-0.1, 0.25), (0.05, 0.1)]
    ]
    fields = [
        perturb_field(pf.perspective_field(c), rng, noise_deg=2.0, sigma_px=0, white_fraction=1)
        for c in cams
    ]
    # sharing nothing, the joint problem separates: each image's own widening (the two
    # estimates agree to 1e-5 px, but H is near-singular here — k1, k2 and the focal
    # correlate at 1.000 — so the points 1e-4 apart where each evaluates it, before and
    # after the solver's last step, give S to 1e-2 of each column)
    alone = pf.calibrate_many(fields, "brown_conrady", shared=())
    assert alone.success, alone.message
    for field, result in zip(fields, alone.results, strict=True):
        single = calibrate(field, "brown_conrady", check_model=False)
        assert result.held_spread == single.held_spread
        scale = np.abs(single.held_sensitivity).max(axis=0)
        np.testing.assert_allclose(
            result.held_sensitivity / scale, single.held_sensitivity / scale, rtol=0, atol=1e-2
        )
        # calibrate_many widens by the prior's S diag(τ²) Sᵀ (it does not use what each
        # image's residuals reveal of the held terms, as calibrate does)
        tau = np.array(list(single.held_spread.values()))
        s = single.held_sensitivity
        widened = single.covariance - single.held_covariance + (s * tau**2) @ s.T
        np.testing.assert_allclose(np.diagonal(result.covariance), np.diagonal(widened), rtol=2e-3)
    # sharing the intrinsics: one sensitivity of the shared parameters for every image
    joint = pf.calibrate_many(fields, "brown_conrady")
    plain = pf.calibrate_many(fields, "brown_conrady", held_spread=None)
    assert joint.success, joint.message
    shared = [joint.results[0].parameter_names.index(n) for n in ("log_focal", "k1", "k2")]
    first = joint.results[0].held_sensitivity[shared]
    for result, bare in zip(joint.results, plain.results, strict=True):
        np.testing.assert_allclose(result.held_sensitivity[shared], first, rtol=1e-12)
        np.testing.assert_allclose(
            result.covariance - result.held_covariance, bare.covariance, rtol=1e-9, atol=0
        )
        assert result.stderr["k1"] > 2 * bare.stderr["k1"]
    assert plain.results[0].held_spread == {}


def test_the_held_columns_at_the_evaluated_point_move_the_influences_to_the_solution() -> None:
    # calibrate's widening takes the held columns where the fit last evaluated its Jacobian
    # (its rays kept) and moves the influences to the polished solution by the fit's linear
    # model: the same columns to first order in the polishing step, influences to second
    camera = lens("brown_conrady", 1.0, k1=-0.2, k2=0.04, p1=1e-3, p2=-8e-4)
    setup = setup_of(field_of(camera, noisy=True), "brown_conrady", max_pixels=None)
    _, fitted = prepare.solve_image(setup, prepare.best_starts(setup))
    assert fitted is not None
    theta, evaluated = fitted.theta, fitted.point.theta
    step = theta - evaluated
    assert 0 < np.abs(step).max() < 1e-3  # the polishing step
    names = tuple(setup.problem.fixed)
    moved = held_columns(fitted.fit, theta, names, evaluated)
    fresh = held_columns(fitted.fit, theta, names)
    for a, b in ((moved.jacobian, fresh.jacobian), (moved.held, fresh.held)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-4 * np.abs(b).max())
    unmoved = held_columns(fitted.fit, evaluated, names)
    # the influences: nearer the solution's than the evaluated point's (the robust loss's
    # clipped curvature leaves the outliers' share at first order)
    gap = np.abs(moved.influence - fresh.influence).max()
    assert gap < np.abs(unmoved.influence - fresh.influence).max() / 3
    # the optimality the widening rests on, Jᵀψ = 0: at rounding for the moved influences
    # (the polishing step solved that linear model), 1.7e-4 at the evaluated point, 6e-6
    # at the solution itself
    gm = moved.jacobian.T @ moved.influence
    ge = unmoved.jacobian.T @ unmoved.influence
    gf = fresh.jacobian.T @ fresh.influence
    assert np.abs(gm).max() < 1e-5 * np.abs(ge).max()
    assert np.abs(gm).max() < np.abs(gf).max()


@pytest.mark.parametrize("seed", [1, 2])
def test_the_widening_moves_at_rounding_level_when_its_columns_do(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the noisy zoo's RADIAL fit (k1, k2 estimated: ten held terms, k4 with k3 absorbed
    # exactly by k1, k2): a 1e-12 relative change of J and J_h moved its widened standard
    # errors by up to 230 % (session 33: a rank cut, a Cholesky and an eigendecomposition
    # astride the exact null direction); now by ~1e-11
    camera = pf.BrownConrady.from_fov(
        160, 120, 1.2, k1=-0.2, k2=0.04, roll=math.radians(8), pitch=math.radians(-15),
        cx=83.0, cy=56.5,
    )  # fmt: skip
    field = perturb_field(pf.perspective_field(camera), seed)
    setup = setup_of(field, "brown_conrady", estimate=("k1", "k2"))
    _, fitted = prepare.solve_image(setup, prepare.best_starts(setup))
    assert fitted is not None
    spread = held.check_held_spread("typical", setup.problem)
    assert len(spread) == 10
    unc = fitted.uncertainty
    arguments = (fitted.fit, fitted.theta, unc, spread, fitted.point.theta)

    def stderr() -> np.ndarray:
        widening = held.held_widening(*arguments)
        assert widening.spread  # it widens
        return np.sqrt(np.diagonal(unc.covariance + widening.covariance))

    base = stderr()
    assert (base > np.sqrt(np.diagonal(unc.covariance)) * 0.5).all()
    own_route = held.held_columns
    rng = np.random.default_rng(0)
    for _ in range(6):

        def perturbed(*args: Any, **kwargs: Any) -> held.HeldColumns:
            c = own_route(*args, **kwargs)
            j, jh = (m * (1 + 1e-12 * rng.standard_normal(m.shape)) for m in (c.jacobian, c.held))
            return held.HeldColumns(j, jh, c.influence, c.curvature)

        monkeypatch.setattr(held, "held_columns", perturbed)
        np.testing.assert_allclose(stderr(), base, rtol=1e-6, atol=0)
