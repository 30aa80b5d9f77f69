"""The summaries' median (one partition) against ``np.median``, bit for bit."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from pfields.metrics.summaries import _median


@given(
    values=st.lists(
        st.floats(0, 4, allow_nan=False) | st.sampled_from([0.0, 1.0, 5e-324]), min_size=1
    )
)
def test_the_summary_median_is_numpys(values):
    errors = np.array(values)
    assert _median(errors, float(np.mean(errors))) == float(np.median(errors))
    with_nan = np.append(errors, np.nan)
    assert math.isnan(_median(with_nan, float(np.mean(with_nan))))


def test_a_large_field_of_errors():
    rng = np.random.default_rng(0)
    for n in (786_432, 786_431):
        errors = np.abs(rng.standard_normal(n)) * 1e-3
        errors[::97] = errors[5]  # ties
        assert _median(errors, float(np.mean(errors))) == float(np.median(errors))
