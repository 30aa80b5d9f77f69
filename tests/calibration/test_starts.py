"""The generic starts' central scale (``generic.central_scale``), kept per model and parameters.

Against the closed forms of two models (the unified model's ``1/(1 + ξ)``, the FOV model's
``2 tan(ω/2) / ω``, both near the axis to ~1e-8, the angle's second-order term), and the
kept values against fresh ones: a second call with other parameters is not the first's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.calibration.generic import _central_scale, central_scale


@pytest.mark.parametrize("xi", [0.0, 0.4, 0.8, 1.6])
def test_unified_central_scale(xi: float) -> None:
    assert central_scale(pf.UnifiedSpherical, {"xi": xi}) == pytest.approx(
        1.0 / (1.0 + xi), rel=1e-7
    )


@pytest.mark.parametrize("omega", [0.3, 0.85, 1.5])
def test_fov_central_scale(omega: float) -> None:
    want = 2.0 * math.tan(omega / 2.0) / omega
    assert central_scale(pf.FieldOfView, {"omega": omega}) == pytest.approx(want, rel=1e-7)


def test_kept_values_are_per_model_and_parameters() -> None:
    _central_scale.cache_clear()
    first = central_scale(pf.UnifiedSpherical, {"xi": 0.5})
    assert central_scale(pf.UnifiedSpherical, {"xi": 0.5}) == first
    assert _central_scale.cache_info().hits == 1
    other = central_scale(pf.UnifiedSpherical, {"xi": 0.9})
    assert other != first
    assert other == pytest.approx(1.0 / 1.9, rel=1e-7)
    assert central_scale(pf.Pinhole, {}) == pytest.approx(1.0, rel=1e-7)


def test_raced_solutions_of_one_basin_are_solved_once():
    """``prepare.distinct_solutions``: the best (and its race iterate) first, each other
    solution once, those within ``SAME_SOLUTION`` of an earlier one dropped."""
    from pfields.calibration.prepare import SAME_SOLUTION, distinct_solutions

    best = np.array([0.1, -0.2, 6.0, 160.0])
    iterate = best + np.array([0.0, 0.0, 0.0, 5e-3])  # the race's, before it went on
    near_best = best * (1 + 0.5 * SAME_SOLUTION)
    near_iterate = iterate + 0.5 * SAME_SOLUTION
    other = best + np.array([0.0, 0.05, 0.0, 0.0])
    near_other = other + 0.5 * SAME_SOLUTION * np.maximum(1.0, np.abs(other))
    apart = best + np.array([2 * SAME_SOLUTION, 0.0, 0.0, 0.0])  # |θ| < 1: absolute 1e-6
    kept = distinct_solutions([best, iterate], [near_best, near_iterate, other, near_other, apart])
    assert len(kept) == 3
    assert kept[0] is best
    assert kept[1] is other
    assert kept[2] is apart
    assert distinct_solutions([best, iterate], []) == [best]
