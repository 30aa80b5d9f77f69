"""Hypothesis strategies and assertions for property-based tests of Perspective Fields.

Like [`numpy.testing`][pfields.testing] and ``hypothesis.extra.numpy``, for users' own test suites
(and pfields' own). Needs hypothesis: ``pip install pfields[testing]``.

Examples
--------
>>> from hypothesis import given
>>> import pfields as pf
>>> from pfields import testing as pft
>>> @given(cam=pft.cameras(max_size=32))
... def test_unit_up(cam):
...     field = pf.perspective_field(cam)
...     pft.assert_fields_close(field, field, up_atol=0, latitude_atol=0)
>>> test_unit_up()
"""

from __future__ import annotations

try:
    import hypothesis  # noqa: F401
except ImportError as error:  # pragma: no cover - exercised without hypothesis installed
    raise ImportError(
        "pfields.testing needs hypothesis; install it with `pip install pfields[testing]`"
    ) from error

from .assertions import (
    assert_cameras_close,
    assert_equivariant,
    assert_fields_close,
    equivariance_tolerance,
)
from .strategies import (
    TRANSFORM_KINDS,
    WARPED,
    TransformFactory,
    cameras,
    crops,
    drawable_models,
    fields,
    homographies,
    transforms,
)

__all__ = [
    "TRANSFORM_KINDS",
    "WARPED",
    "TransformFactory",
    "assert_cameras_close",
    "assert_equivariant",
    "assert_fields_close",
    "cameras",
    "crops",
    "drawable_models",
    "equivariance_tolerance",
    "fields",
    "homographies",
    "transforms",
]
