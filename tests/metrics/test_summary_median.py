"""The summaries' median (one partition) against ``np.median``, bit for bit."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pfields.metrics import summaries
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


def _median_by_sample(errors, sample):
    """``_median`` with the bracket tried at every size and a sample of ``sample``."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(summaries, "_SELECT_MIN", 1)
        patch.setattr(summaries, "_SAMPLE", sample)
        return _median(errors, float(np.mean(errors)))


@given(
    values=st.lists(
        st.floats(0, 4, allow_nan=False)
        | st.sampled_from([0.0, 1.0, 5e-324, 2.0, 2.0 + 4.440892098500626e-16]),
        min_size=1,
        max_size=400,
    ),
    sample=st.integers(1, 64),
)
def test_the_bracketed_selection_is_numpys_median(values, sample):
    # small samples: brackets that miss (the fallback) and that hit, ties at their edges
    errors = np.array(values)
    assert _median_by_sample(errors, sample) == float(np.median(errors))
    assert math.isnan(_median_by_sample(np.append(errors, np.nan), sample))  # as np.median


@pytest.mark.parametrize("n", [32_768, 32_769, 786_432, 786_433])
def test_adversarial_large_inputs(n):
    rng = np.random.default_rng(n)
    step = max(1, n // summaries._SAMPLE)
    cases = {
        "random": np.abs(rng.standard_normal(n)),
        "sorted": np.sort(rng.random(n)),
        "reversed": np.sort(rng.random(n))[::-1].copy(),
        "two values": rng.integers(0, 2, n).astype(np.float64),
        "one value": np.full(n, 0.25),
        # the sampled positions hold the smallest values: the bracket misses the middle
        "stride pattern": np.where(np.arange(n) % step == 0, 0.0, 1.0 + rng.random(n)),
        "stride pattern, high": np.where(np.arange(n) % step == 0, 9.0, rng.random(n)),
        "ties at the middle": np.concatenate([np.zeros(n // 2 - 3), np.ones(n - n // 2 + 3)]),
        "subnormal": rng.integers(0, 5, n) * 5e-324,
    }
    for name, errors in cases.items():
        assert _median(errors, float(np.mean(errors))) == float(np.median(errors)), name


def test_the_bracket_holds_on_a_field_and_misses_a_stride_pattern():
    # the fast path is taken where it should be (and the fallback only on a pattern)
    rng = np.random.default_rng(3)
    n = 786_432
    errors = np.abs(rng.standard_normal(n)) * 1e-3
    k = n // 2
    low, high = summaries._middle(errors, k)
    part = np.partition(errors, (k - 1, k))
    assert (low, high) == (part[k - 1], part[k])
    step = n // summaries._SAMPLE
    pattern = np.where(np.arange(n) % step == 0, 0.0, 1.0)
    assert summaries._middle(pattern, k) is None
