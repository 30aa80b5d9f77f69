"""Every public function, class and method, called with hostile arguments.

Only ``PFieldsError`` may escape (and, for paths, the operating system's ``OSError``);
every field and camera returned keeps its invariants; no input array is modified. The
list of callables is discovered (harness.public_callables), the arguments come from the
table of argument names (hostile.strategy_for): a new public function is fuzzed by
being exported.
"""

from __future__ import annotations

import functools
import inspect
import math
from typing import Any

import numpy as np
import pytest
from harness import EXCLUDED, Public, call, public_callables
from hostile import (
    NO_DEFAULT,
    domain_cameras,
    fields_valid,
    floats_in,
    homographies_any,
    number,
    quietly,
    sizes,
    strategy_for,
)
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields import transforms as tr

PUBLIC = public_callables()


@functools.cache
def indices() -> st.SearchStrategy[Any]:
    """Indices of a field: ints, slices with steps, Ellipsis, None, masks, tuples, junk."""
    one = st.one_of(
        st.integers(-12, 12),
        st.sampled_from([10**9, -(10**9), 2**63, 10**400, True, np.int64(1), 1.0, "a", None]),
        st.builds(
            slice,
            st.one_of(st.none(), st.integers(-9, 9)),
            st.one_of(st.none(), st.integers(-9, 9)),
            st.one_of(st.none(), st.integers(-3, 3).filter(bool), st.just(10**9)),
        ),
        st.just(Ellipsis),
        st.lists(st.integers(-5, 5), max_size=3).map(np.array),
        st.lists(st.booleans(), max_size=4).map(lambda b: np.array(b, dtype=bool)),
    )
    return st.one_of(one, st.lists(one, max_size=4).map(tuple))


@functools.cache
def _transform(name: str) -> st.SearchStrategy[Any]:
    size = st.tuples(st.integers(1, 8), st.integers(1, 8))
    bound = st.one_of(st.none(), size)

    fallback = {
        "Crop": lambda: tr.Crop(0, 0, 1, 1),
        "Rot90": tr.Rot90,
        "Resize": lambda: tr.Resize(3, 2),
        "Rotate": lambda: tr.Rotate(0.2),
        "Homography": lambda: tr.Homography(np.eye(3), 4, 3),
    }.get(name, tr.HFlip)

    def build(factory: Any) -> Any:
        return quietly(factory, fallback)

    if name == "Crop":
        made = st.tuples(
            st.integers(0, 3), st.integers(0, 3), st.integers(1, 6), st.integers(1, 6), bound
        )
        return made.map(lambda a: build(lambda: tr.Crop(*a[:4], input_size=a[4])))
    if name in ("HFlip", "VFlip"):
        cls = getattr(tr, name)
        return bound.map(lambda s: cls(input_size=s))
    if name == "Rot90":
        return st.tuples(st.integers(-5, 5), bound).map(
            lambda a: build(lambda: tr.Rot90(a[0], input_size=a[1]))
        )
    if name == "Resize":
        return st.tuples(st.integers(1, 8), st.integers(1, 8), bound).map(
            lambda a: build(lambda: tr.Resize(a[0], a[1], input_size=a[2]))
        )
    if name == "Rotate":
        centre = st.one_of(st.none(), st.tuples(floats_in(-5, 5), floats_in(-5, 5)))
        return st.tuples(floats_in(-7, 7), centre, bound).map(
            lambda a: build(lambda: tr.Rotate(a[0], a[1], input_size=a[2]))
        )
    if name == "Homography":
        return st.tuples(homographies_any(), st.integers(1, 8), st.integers(1, 8), bound).map(
            lambda a: build(lambda: tr.Homography(a[0], a[1], a[2], input_size=a[3]))
        )
    from pfields.testing import transforms

    return st.one_of(
        st.tuples(size)
        .flatmap(lambda s: transforms(width=s[0][0], height=s[0][1]))
        .map(lambda t: t if isinstance(t, tr.Compose) else tr.Compose([t])),
        st.lists(st.sampled_from([tr.HFlip(), tr.Rot90(1), tr.Resize(4, 3)]), max_size=3).map(
            tr.Compose
        ),
    )


@functools.cache
def receiver(kind: str) -> st.SearchStrategy[Any]:
    if kind.startswith("camera:"):
        model = kind.split(":", 1)[1]
        # domain_cameras("warped") falls back to the base camera when no warp is accepted:
        # a method's receiver must be an instance of its model.
        cls = pf.cameras.MODELS[model]
        strategies = [domain_cameras(model).filter(lambda c: isinstance(c, cls))]
        if model in pf.testing.drawable_models() or model == "warped":
            strategies.append(pf.testing.cameras(models=(model,), max_size=10))
        return st.one_of(*strategies)
    if kind == "field":
        return fields_valid()
    return _transform(kind.split(":", 1)[1])


#: Per-callable argument strategies that differ from the table by name.
OVERRIDES: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "PerspectiveField.__getitem__": {"index": indices()},
    "pfields.PerspectiveField": {
        "up": st.one_of(
            fields_valid().map(lambda f: np.array(f.up)), strategy_for("xy", NO_DEFAULT)
        ),
        "latitude": st.one_of(
            fields_valid().map(lambda f: np.array(f.latitude)), strategy_for("latitude", NO_DEFAULT)
        ),
    },
    "pfields.synthetic_panorama": {"width": sizes(), "height": sizes()},
}


def _keyword_values(data: st.DataObject, public: Public, receiver_value: Any) -> dict[str, Any]:
    """Values for ``**kwargs`` parameters: the model's own parameters, or replace()'s fields."""
    names: list[str] = []
    target = (
        receiver_value if receiver_value is not None else getattr(public.function, "__self__", None)
    )
    if isinstance(target, type) and issubclass(target, pf.IntrinsicCamera):
        names = [p.name for p in target.parameters] + ["k1", "bogus"]
    elif isinstance(target, pf.Camera):
        import dataclasses

        names = [f.name for f in dataclasses.fields(target)] + ["bogus"]
    chosen = data.draw(st.lists(st.sampled_from(names), unique=True, max_size=3)) if names else []
    return {
        n: data.draw(strategy_for(n, NO_DEFAULT) if n not in ("fx", "fy") else number(0.1, 50))
        for n in chosen
    }


def draw_call(data: st.DataObject, public: Public) -> tuple[tuple[Any, ...], dict[str, Any]]:
    args: list[Any] = []
    kwargs: dict[str, Any] = {}
    target = None
    if public.receiver is not None:
        target = data.draw(receiver(public.receiver), label="self")
        args.append(target)
    try:
        signature = inspect.signature(public.function)
    except (TypeError, ValueError):
        return tuple(args), kwargs
    overrides = OVERRIDES.get(public.name, {})
    parameters = list(signature.parameters.values())
    if public.receiver is not None and parameters and parameters[0].name in ("self", "cls"):
        parameters = parameters[1:]
    for p in parameters:
        if p.kind is p.VAR_POSITIONAL:
            continue
        if p.kind is p.VAR_KEYWORD:
            kwargs.update(_keyword_values(data, public, target))
            continue
        default = NO_DEFAULT if p.default is p.empty else p.default
        strategy = overrides[p.name] if p.name in overrides else strategy_for(p.name, default)
        value = data.draw(strategy, label=p.name)
        if default is not NO_DEFAULT and value is default and p.kind is not p.POSITIONAL_ONLY:
            continue
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and not kwargs:
            args.append(value)
        else:
            kwargs[p.name] = value
    return tuple(args), kwargs


def _unit_rays(result: Any) -> list[str]:
    rays, valid = result
    r = np.asarray(rays, dtype=np.float64)[valid]
    if r.size and np.abs(np.linalg.norm(r, axis=-1) - 1).max() > (
        1e-6 if rays.dtype == np.float32 else 1e-12
    ):
        return ["unproject returned non-unit rays where valid"]
    if not np.isnan(np.asarray(rays)[~valid]).all():
        return ["unproject returned numbers where invalid"]
    return []


def _finite_where_valid(result: Any) -> list[str]:
    xy, valid = result
    if not np.isfinite(np.asarray(xy)[valid]).all():
        return ["project returned non-finite pixels where valid"]
    if not np.isnan(np.asarray(xy)[~valid]).all():
        return ["project returned numbers where invalid"]
    return []


def _unit_vector(result: Any) -> list[str]:
    v = np.asarray(result, dtype=np.float64)
    if not (np.isfinite(v).all() and abs(np.linalg.norm(v) - 1) < 1e-12):
        return [f"not a unit vector: {v}"]
    return []


def _rotation(result: Any) -> list[str]:
    r = np.asarray(result, dtype=np.float64)
    if not (np.isfinite(r).all() and np.allclose(r @ r.T, np.eye(3), atol=1e-12)):
        return ["not a rotation matrix"]
    return []


def _roll_pitch(result: Any) -> list[str]:
    roll, pitch = result
    if not (math.isfinite(roll) and -math.pi <= roll <= math.pi and abs(pitch) <= math.pi / 2):
        return [f"roll, pitch out of range: {result}"]
    return []


def check_for(public: Public) -> Any:
    name = public.name
    if name.endswith(".unproject"):
        return _unit_rays
    if name.endswith(".project"):
        return _finite_where_valid
    if name in ("pfields.up_direction", "pfields.interop.geocalib.gravity_from_roll_pitch"):
        return _unit_vector
    if name == "pfields.camera_from_world":
        return _rotation
    if name == "pfields.roll_pitch_from_up":
        return _roll_pitch
    return None


# Slow callables get fewer examples in ci (their cost is seconds, not milliseconds).
_SLOW = {
    "pfields.calibrate": (6, 1000),
    "pfields.rank_by_apfd": (6, 1000),
    "pfields.object_cutout": (6, 1000),
    "pfields.dataset.run": (4, 1000),
    "pfields.evaluation.evaluate_paths": (6, 1000),
    "pfields.sample_cameras": (8, 1000),
    "pfields.demo.run_demo": (4, 1000),
    "pfields.batch.calibrate_files": (6, 1000),
}


#: Escapes another helper's work fixes (issue 14's items they own), until it is merged.
PENDING: dict[str, str] = {}


def _marks(public: Public) -> Any:
    reason = PENDING.get(public.name)
    if reason is None:
        return public
    return pytest.param(public, marks=pytest.mark.xfail(reason=reason, strict=False))


@pytest.mark.parametrize("public", [_marks(p) for p in PUBLIC], ids=repr)
def test_only_pfields_errors_escape(public: Public, fuzz_files: Any) -> None:
    ci, deep = _SLOW.get(public.name, (10, 1000))

    @fuzz(ci=ci, deep=deep)
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        args, kwargs = draw_call(data, public)
        call(public, args, kwargs, check_for(public))

    run()


def test_every_public_callable_is_fuzzed() -> None:
    """The discovered list covers the package's exports (a new export joins it)."""
    names = {p.name for p in PUBLIC}
    for module in ("pfields", "pfields.transforms", "pfields.metrics", "pfields.io"):
        mod = __import__(module, fromlist=["__all__"])
        for n in mod.__all__:
            obj = getattr(mod, n)
            if inspect.isfunction(obj) or (
                inspect.isclass(obj)
                and not issubclass(obj, BaseException)
                and not inspect.isabstract(obj)
            ):
                q = f"{module}.{n}"
                covered = any(
                    getattr(p.function, "__qualname__", None) == getattr(obj, "__qualname__", n)
                    for p in PUBLIC
                )
                assert covered or q in EXCLUDED, f"{q} is not fuzzed"
    for model in pf.cameras.MODELS:
        assert any(p.receiver == f"camera:{model}" for p in PUBLIC), f"model {model} is not fuzzed"
    assert len(names) > 150
