"""Every law of pfields.testing.laws, for every registered model (registration is enough)."""

from __future__ import annotations

import pytest

import pfields as pf
from pfields.testing import laws

MODELS = sorted(pf.MODELS)
CALIBRATABLE = [m for m in MODELS if issubclass(pf.MODELS[m], pf.IntrinsicCamera)]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize(
    "law", ["round_trips", "fields", "transforms", "io", "render", "reproject"], ids=lambda n: n
)
def test_law(law: str, model: str) -> None:
    laws.LAWS[law](model, max_examples=25)


@pytest.mark.parametrize("model", CALIBRATABLE)
def test_calibration_law(model: str) -> None:
    laws.check_calibration(model, max_examples=10)


def test_every_registered_model_is_tested() -> None:
    assert {"pinhole", "unified", "equirectangular", "warped"} <= set(MODELS)
    assert set(laws.LAWS) == {
        "round_trips",
        "fields",
        "transforms",
        "io",
        "render",
        "reproject",
        "calibration",
    }
