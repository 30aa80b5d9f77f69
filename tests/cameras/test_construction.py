"""A camera of Python floats takes the checks' fast path; it accepts and refuses as the checks do.

``IntrinsicCamera.__post_init__`` answers at once for a camera whose values are Python floats
inside their domains (``_passes_as_floats``); any other value goes through the checks, which
clean it (an ``np.float64`` becomes a float) or raise. The same values given as floats and as
``np.float64`` must give the same camera or the same error, at and beyond every bound.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pfields.cameras import MODELS, IntrinsicCamera
from pfields.cameras._intrinsic import _passes_as_floats
from pfields.limits import EXTENT_LIMIT, FOCAL_LIMIT, MAX_PIXELS, MAX_SIZE

INTRINSIC = sorted(name for name, cls in MODELS.items() if issubclass(cls, IntrinsicCamera))
W, H = 320, 240


def _base(cls: type[IntrinsicCamera]) -> dict[str, object]:
    own = {p.name: float(p.default) for p in cls.parameters}
    return {"fx": 250.0, "fy": 260.0, "cx": 161.0, "cy": 118.5, **own, "roll": 0.1, "pitch": -0.2}


def _around(value: float) -> list[float]:
    """``value`` and the floats next to it on either side."""
    return [np.nextafter(value, -math.inf), value, np.nextafter(value, math.inf)]


def _probes(cls: type[IntrinsicCamera], base: dict[str, object]) -> list[tuple[str, float]]:
    """``(field, value)``: inside, at and just beyond every bound, and not finite."""
    special = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e300]
    out = [(name, v) for name in base for v in special]
    out += [(f, v) for f in ("fx", "fy") for v in (*_around(0.0), *_around(FOCAL_LIMIT))]
    for c, f, size in (("cx", "fx", W), ("cy", "fy", H)):
        reach = EXTENT_LIMIT * float(base[f])  # type: ignore[arg-type]
        out += [(c, v) for v in (*_around(size - reach), *_around(reach))]
        out += [(f, v) for f in (f,) for v in _around(size / (2 * EXTENT_LIMIT))]
    for p in cls.parameters:
        low, high = p.domain
        out += [(p.name, v) for v in (*_around(low), *_around(high), *p.typical)]
    out += [("roll", v) for v in (*_around(-2 * math.pi), *_around(2 * math.pi), 3.0)]
    out += [("pitch", v) for v in (*_around(-math.pi / 2), *_around(math.pi / 2), 1.0)]
    return [(name, float(v)) for name, v in out]


def _unchecked(cls: type[IntrinsicCamera], values: dict) -> IntrinsicCamera:
    """A camera holding ``values`` as they are (``__post_init__`` not run)."""
    camera = object.__new__(cls)
    for name, value in {"width": W, "height": H, **values}.items():
        object.__setattr__(camera, name, value)
    return camera


def _outcome(cls: type[IntrinsicCamera], width: object, height: object, values: dict) -> object:
    try:
        return cls(width, height, **values)
    except Exception as error:  # the error's type and message are the outcome
        return type(error), re.sub(r"np\.(float64|int64)\(([^)]*)\)", r"\2", str(error))


@pytest.mark.parametrize("model", INTRINSIC)
def test_floats_and_numpy_floats_agree(model: str) -> None:
    cls = MODELS[model]
    base = _base(cls)
    accepted = refused = 0
    for name, value in _probes(cls, base):
        floats = {**base, name: value}
        numpy = {k: np.float64(v) for k, v in floats.items()}
        fast, checked = _outcome(cls, W, H, floats), _outcome(cls, W, H, numpy)
        if isinstance(checked, tuple):
            assert fast == checked, (name, value)
            refused += 1
            continue
        assert isinstance(fast, cls), (name, value, fast)
        assert _passes_as_floats(fast)
        assert not _passes_as_floats(_unchecked(cls, numpy))
        assert fast == checked
        assert fast._plain
        assert fast.batch_shape == ()
        for field in cls._batch_fields():  # the checks stored floats too, bit for bit
            a, b = getattr(fast, field), getattr(checked, field)
            assert type(a) is float
            assert type(b) is float
            assert np.array_equal(a, b)
            assert math.copysign(1, a) == math.copysign(1, b)
        accepted += 1
    assert accepted > 10
    assert refused > 10


@pytest.mark.parametrize(
    ("width", "height"),
    [(1, 1), (MAX_SIZE, 4), (MAX_SIZE + 1, 4), (0, 5), (-3, 5), (32766, 32766), (16384, 16384)],
)
def test_sizes_agree(width: int, height: int) -> None:
    cls = MODELS["pinhole"]
    values = _base(cls)
    fast = _outcome(cls, width, height, values)
    checked = _outcome(cls, np.int64(width), np.int64(height), values)
    if isinstance(checked, tuple):
        assert fast == checked
    else:
        assert fast == checked
        assert type(fast.width) is int
        assert type(checked.width) is int
        assert fast.width * fast.height <= MAX_PIXELS


def test_a_bool_is_not_a_size() -> None:
    error = _outcome(MODELS["pinhole"], True, 5, _base(MODELS["pinhole"]))
    assert isinstance(error, tuple)
    assert "width must be a whole number" in error[1]


def test_other_values_take_the_checks() -> None:
    """Ints, NumPy scalars and 0-d arrays are cleaned into floats by the checks."""
    cls = MODELS["brown_conrady"]
    for value in (300, np.float32(300.0), np.array(300.0), np.int16(300)):
        cam = cls(W, H, value, 300.0, 160.0, 120.0, k1=0.01)
        assert type(cam.fx) is float
        assert cam.fx == 300.0
        assert _passes_as_floats(cam)
