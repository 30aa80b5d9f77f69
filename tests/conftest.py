"""Hypothesis profiles: ``ci`` (default, derandomised) and ``dev`` (fast); the compiled
kernels' fixture every layer's kernel tests share."""

import os
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import TYPE_CHECKING

import pytest
from hypothesis import HealthCheck, settings

if TYPE_CHECKING:
    from pfields._compiled import Kernels

settings.register_profile(
    "ci",
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("dev", max_examples=15, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="module")
def any_grid_size() -> Iterator[Callable[["Kernels"], ModuleType]]:
    """Every grid takes the compiled kernels (``MIN_PIXELS`` 0) in this test module, with
    numba installed and no kernel failure recorded before or after; gives the function
    that loads a layer's ``Kernels`` (its module, asserted loaded)."""
    pytest.importorskip("numba")
    from pfields import _compiled

    def load(kernels: "Kernels") -> ModuleType:
        module = kernels.module()
        assert module is not None
        return module

    size = _compiled.MIN_PIXELS
    _compiled.MIN_PIXELS = 0
    yield load
    _compiled.MIN_PIXELS = size
    assert not _compiled._failed, _compiled._failed
