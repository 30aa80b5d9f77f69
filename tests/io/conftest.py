"""Shared helpers of the field-file tests."""

from __future__ import annotations

import numpy as np
import pytest


def _same(a, b):
    """Two fields with the same dtype and the same bits (NaN equal to NaN)."""
    return (
        a.dtype == b.dtype
        and np.array_equal(a.up, b.up, equal_nan=True)
        and np.array_equal(a.latitude, b.latitude, equal_nan=True)
        and np.array_equal(a.valid, b.valid)
    )


@pytest.fixture(scope="session")  # session-wide: hypothesis tests take it too
def same():
    """``same(a, b)``: whether two fields are bit for bit the same, dtype included."""
    return _same
