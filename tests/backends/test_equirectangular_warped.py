"""float32 on the generic route for the equirectangular and Warped models.

The generic route computes every stage in the parameters' dtype. Measured over the 160
cameras of ``cameras_of`` (seeds 0–19, 8 cameras each; Warped: homographies of pinholes):
up vectors within 5.7e-6 rad (equirectangular) and 2.2e-5 rad (Warped) of the float64
NumPy field, latitudes within 6e-7 rad, the same validity. The bounds tested, and stated
in docs/cameras.md: 1e-5 and 4e-5 rad (up), 1e-6 rad (latitude).
"""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf

from .conftest import angle_between, cameras_of

torch = pytest.importorskip("torch")

BOUNDS = {"equirectangular": 1e-5, "warped": 4e-5}


@pytest.mark.parametrize("like", ["torch", "numpy"])
@pytest.mark.parametrize("model", sorted(BOUNDS))
def test_float32_batches_are_within_the_stated_bound_of_float64(model, like):
    zero = torch.empty(0, dtype=torch.float32) if like == "torch" else np.empty(0, np.float32)
    worst_up = worst_latitude = 0.0
    for seed in range(20):
        cams = cameras_of(model, n=8, seed=seed)
        f32 = pf.perspective_field(pf.stack(cams, like=zero))
        f64 = pf.perspective_field(pf.stack(cams))
        up, latitude, valid = (np.asarray(a) for a in (f32.up, f32.latitude, f32.valid))
        assert up.dtype == np.float32
        np.testing.assert_array_equal(valid, f64.valid)
        worst_up = max(worst_up, angle_between(up[valid].astype(float), f64.up[valid]).max())
        worst_latitude = max(worst_latitude, np.abs(latitude[valid] - f64.latitude[valid]).max())
    assert worst_up <= BOUNDS[model]
    assert worst_latitude <= 1e-6
