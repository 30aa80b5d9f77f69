"""``calibrate``'s work is bounded by ``max_iterations`` (issue 26, issue 25 item 4).

Degenerate and special-case fields of every calibratable model — a pinhole field (the
special case of every model with focal lengths), the model's own default camera, constant
fields, nearly constant ones, fields constant in one of their two parts, random and mostly
invalid fields — with a random ``max_iterations``. The solver's evaluations are counted
independently of what the result reports (a wrapper around every solve's ``evaluate``),
and must stay within the budget: each iteration evaluates the residuals once and their
Jacobian at most once. A generous alarm is a hang detector only; no assertion is on time.
"""

from __future__ import annotations

import contextlib
import math
import signal
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields.calibration import calibratable_models, fit
from pfields.cameras import MODELS

#: Seconds after which a call counts as hung (a bounded call takes well under a second).
HANG = 120


@contextlib.contextmanager
def _hang_detector(seconds: int):
    def hung(signum, frame):
        raise AssertionError(f"calibrate ran for more than {seconds} s: a hang")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def _counted(monkeypatch):
    """Count every evaluation the solver makes, by wrapping each solve's ``evaluate``."""
    counts = {"residuals": 0, "jacobians": 0}
    solve = fit.levenberg_marquardt

    def counting(evaluate, *args, **kwargs):
        def wrapped(theta, jacobian):
            counts["jacobians" if jacobian else "residuals"] += 1
            return evaluate(theta, jacobian)

        return solve(wrapped, *args, **kwargs)

    monkeypatch.setattr(fit, "levenberg_marquardt", counting)
    yield counts


@st.composite
def hard_fields(draw: st.DrawFn, model: str) -> tuple[str, pf.PerspectiveField]:
    kind = draw(
        st.sampled_from(
            [
                "pinhole",
                "default",
                "constant",
                "nearly constant",
                "constant latitude",
                "constant up",
                "random",
                "mostly invalid",
            ]
        )
    )
    h, w = draw(st.integers(2, 24)), draw(st.integers(2, 32))
    roll, pitch = draw(st.floats(-0.5, 0.5)), draw(st.floats(-1.2, 1.2))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    vfov = draw(st.floats(0.3, 1.8))
    if kind == "pinhole":
        return kind, pf.perspective_field(pf.Pinhole.from_fov(w, h, vfov, roll=roll, pitch=pitch))
    if kind == "default":
        camera = MODELS[model].from_fov(w, h, min(vfov, 1.0), roll=roll, pitch=pitch)
        return kind, pf.perspective_field(camera)
    base = pf.perspective_field(pf.Pinhole.from_fov(w, h, vfov, roll=roll, pitch=pitch))
    angle = draw(st.floats(-math.pi, math.pi))
    constant_up = np.broadcast_to([math.sin(angle), -math.cos(angle)], (h, w, 2))
    constant_latitude = np.full((h, w), draw(st.floats(-1.5, 1.5)))
    if kind == "constant":
        return kind, pf.PerspectiveField(constant_up, constant_latitude)
    if kind == "nearly constant":
        noise = draw(st.sampled_from([1e-12, 1e-9, 1e-6]))
        up = constant_up + noise * rng.standard_normal((h, w, 2))
        return kind, pf.PerspectiveField(
            up, constant_latitude + noise * rng.standard_normal((h, w))
        )
    if kind == "constant latitude":
        return kind, pf.PerspectiveField(base.up, constant_latitude)
    if kind == "constant up":
        return kind, pf.PerspectiveField(constant_up, base.latitude)
    if kind == "random":
        up = rng.standard_normal((h, w, 2))
        return kind, pf.PerspectiveField(up, rng.uniform(-1.5, 1.5, (h, w)))
    valid = rng.random((h, w)) < 0.1
    return kind, pf.PerspectiveField(base.up, base.latitude, valid)


@pytest.mark.parametrize("model", calibratable_models())
@fuzz(ci=4, deep=100)
@given(data=st.data())
def test_max_iterations_bounds_the_work(model, data, monkeypatch):
    kind, field = data.draw(hard_fields(model), label="field")
    budget = data.draw(st.integers(1, 60), label="max_iterations")
    with (
        _counted(monkeypatch) as counts,
        _hang_detector(HANG),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("error", RuntimeWarning)
        result = pf.calibrate(field, model=model, max_iterations=budget)
    assert result.nfev <= budget, (kind, result.nfev, budget)
    assert result.iterations <= budget, (kind, result.iterations, budget)
    # the independent count: one residual evaluation a trial, one Jacobian at most
    assert counts["residuals"] + counts["jacobians"] <= 2 * budget, (kind, counts, budget)
    assert counts["jacobians"] <= budget, (kind, counts, budget)
    assert result.nfev <= counts["residuals"] + counts["jacobians"]  # none unreported


@pytest.mark.parametrize("model", calibratable_models())
def test_a_constant_field_ends_at_once(model):
    """No camera of the domain is determined by a constant field: no solve is run."""
    up = np.broadcast_to([0.0, -1.0], (24, 32, 2))
    result = pf.calibrate(pf.PerspectiveField(up, np.full((24, 32), 0.3)), model=model)
    assert not result.success
    assert result.nfev == 0
    assert result.message.startswith("the field is constant")


@pytest.mark.parametrize("model", ["double_sphere", "eucm", "fov", "unified", "division"])
def test_a_model_fitted_to_its_special_case_stops_at_it(model):
    """The pinhole field fitted by a model that contains the pinhole: the model's own
    parameters end at the special case (ξ = α = 0, ω = 0, ...), in a quarter of the default
    budget (the generic plugin solves from three starts; before, the double sphere crawled
    along the valley where ξ and α trade off to first order and spent 1,400 iterations)."""
    camera = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=5, pitch_deg=-10)
    result = pf.calibrate(pf.perspective_field(camera), model=model, max_iterations=200)
    assert result.nfev <= 50, result.nfev
    fitted = result.camera
    assert fitted is not None
    for parameter in MODELS[model].parameters:
        if parameter.estimated:
            assert abs(getattr(fitted, parameter.name) - parameter.default) < 1e-6, fitted
    np.testing.assert_allclose(
        [fitted.fy, fitted.cx, fitted.cy, fitted.roll, fitted.pitch],
        [camera.fy, camera.cx, camera.cy, camera.roll, camera.pitch],
        rtol=1e-6,
        atol=1e-6,
    )


def test_a_budget_spent_on_the_coarse_pass_is_reported_as_such():
    """A large grid is first fitted on a coarse one; if that spends the budget, the result
    says the budget ran out (not that the solver diverged) and counts what was spent."""
    camera = pf.KannalaBrandt.from_degrees(200, 150, vfov_deg=120, pitch_deg=-10, k1=0.05)
    field = pf.perspective_field(camera)
    result = pf.calibrate(field, model="kannala_brandt", max_pixels=None, max_iterations=3)
    assert not result.success
    assert "evaluation budget (max_iterations = 3) is exhausted" in result.message
    assert 0 < result.nfev <= 3
    enough = pf.calibrate(field, model="kannala_brandt", max_pixels=None, max_iterations=200)
    assert enough.success, enough.message
    assert enough.nfev <= 200
