"""``calibrate`` never raises for a field it accepts: it reports ``success=False`` instead.

Fields: clean and noisy fields of realistic and extreme cameras (every registered model),
random and constant fields, tiny fields (1×1 to 3×3), fields with most pixels invalid;
every calibratable model, with random options.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from harness import camera_problems
from hostile import domain_cameras, fields_valid, quietly, realistic_cameras
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields.calibration import calibratable_models


@st.composite
def image_fields(draw: st.DrawFn) -> pf.PerspectiveField:
    kind = draw(st.sampled_from(["clean", "noisy", "random", "constant", "tiny"]))
    if kind in ("clean", "noisy"):
        cam = draw(st.one_of(realistic_cameras(max_size=16), domain_cameras()))
        field = quietly(lambda: pf.perspective_field(cam), lambda: None)
        if field is None:
            field = pf.perspective_field(pf.Pinhole.from_fov(6, 5, 1.0))
        if kind == "noisy":
            seed = draw(st.integers(0, 2**16))
            field = pf.perturb_field(field, seed, noise_deg=draw(st.sampled_from([1.0, 10.0])))
        return field
    if kind == "constant":
        h, w = draw(st.integers(1, 6)), draw(st.integers(1, 6))
        angle = draw(st.floats(-math.pi, math.pi))
        up = np.broadcast_to([math.cos(angle), math.sin(angle)], (h, w, 2))
        return pf.PerspectiveField(up, np.full((h, w), draw(st.floats(-1.5, 1.5))))
    if kind == "tiny":
        cam = draw(realistic_cameras(max_size=3))
        return quietly(
            lambda: pf.perspective_field(cam),
            lambda: pf.perspective_field(pf.Pinhole(2, 2, 1, 1, 1, 1)),
        )
    field = draw(fields_valid())
    if len(field.shape) != 2:
        field = pf.perspective_field(pf.Pinhole.from_fov(4, 3, 1.0))
    return field


@pytest.mark.parametrize("model", calibratable_models())
@fuzz(ci=3, deep=100)
@given(data=st.data())
def test_calibrate_never_raises_for_a_field_it_accepts(model, data, fuzz_files):
    field = data.draw(image_fields(), label="field")
    options = data.draw(
        st.fixed_dictionaries(
            {},
            optional={
                "separate_focals": st.booleans(),
                "estimate_principal_point": st.booleans(),
                "loss": st.sampled_from(["linear", "huber", "soft_l1", "cauchy", "arctan"]),
                "max_pixels": st.one_of(st.none(), st.integers(1, 64)),
                "up_weight": st.floats(0, 1),
                "max_iterations": st.integers(1, 20),
                "loss_scale": st.floats(1e-6, 1.0),
            },
        ),
        label="options",
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        result = pf.calibrate(field, model=model, **options)
    assert isinstance(result.success, bool)
    assert isinstance(result.message, str)
    if result.camera is not None:
        assert camera_problems(result.camera) == []
        assert (result.camera.height, result.camera.width) == field.shape
    if result.success:
        assert result.camera is not None
        assert math.isfinite(result.cost)
