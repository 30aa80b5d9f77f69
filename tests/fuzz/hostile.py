"""Hostile inputs for the fuzz suite: values, arrays, cameras, fields, images, paths.

Every strategy mixes values a caller may legitimately pass (small, so that calls stay
fast) with values a hostile or careless caller passes: extreme but finite floats, NaN and
infinities, integers beyond float range, bools, NumPy scalars and 0-d arrays, strings,
None, wrong shapes and dtypes (float16, complex, object, bool), lists, non-contiguous,
negative-stride, Fortran-ordered and read-only arrays, empty arrays.
"""

from __future__ import annotations

import dataclasses
import fractions
import functools
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

import pfields as pf
from pfields.cameras import MODELS, IntrinsicCamera, Warped

# -- scalars -------------------------------------------------------------------------------

#: Numbers that are not numbers a function should accept silently.
WEIRD_NUMBERS: tuple[Any, ...] = (
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    5e-324,
    -5e-324,
    1e-300,
    -0.0,
    0.0,
    2.0**53 + 2,
    10**400,
    -(10**400),
    2**63,
    True,
    False,
    np.float16(65504.0),
    np.float16(np.nan),
    np.float32(3.4e38),
    np.float32(1e-45),
    np.int64(2**62),
    np.uint64(2**64 - 1),
    np.int8(-128),
    np.bool_(True),
    np.array(1.5),
    np.array(np.nan),
    np.array([1.0]),
    np.array([1.0, 2.0]),
    1j,
    np.complex128(1 + 1j),
    fractions.Fraction(1, 3),
)

#: Values of the wrong kind altogether.
WEIRD_OBJECTS: tuple[Any, ...] = (
    None,
    "1.0",
    "",
    "nan",
    b"1",
    [],
    [1.0],
    (1.0, 2.0),
    {},
    {"a": 1},
    object(),
    print,
    Ellipsis,
    slice(None),
    np.zeros(0),
    np.zeros((2, 0)),
    np.array(["a", "b"]),
    np.array([object()], dtype=object),
)


def quietly(make: Callable[[], Any], fallback: Callable[[], Any]) -> Any:
    """``make()``, or ``fallback()`` when it fails in any way (strategies must not fail:
    the functions they call are fuzzed on their own)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with np.errstate(all="ignore"):
                return make()
    except Exception:
        return fallback()


@functools.cache
def weird() -> st.SearchStrategy[Any]:
    """Any hostile scalar or object."""
    return st.sampled_from(WEIRD_NUMBERS + WEIRD_OBJECTS)


@functools.cache
def floats_in(low: float, high: float) -> st.SearchStrategy[float]:
    """Plain floats in ``[low, high]``."""
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


@functools.cache
def any_float() -> st.SearchStrategy[Any]:
    """Every float (NaN, infinities, subnormals, ±1e308) and NumPy float scalars."""
    return st.one_of(
        st.floats(),
        st.floats(width=32).map(np.float32),
        st.floats(width=16).map(np.float16),
    )


@functools.cache
def number(low: float, high: float) -> st.SearchStrategy[Any]:
    """Mostly plain numbers in ``[low, high]``; sometimes anything."""
    return st.one_of(
        floats_in(low, high),
        floats_in(low, high),
        st.integers(int(max(low, -1e9)), int(min(high, 1e9))) if high - low >= 1 else st.nothing(),
        any_float(),
        weird(),
    )


@functools.cache
def sizes() -> st.SearchStrategy[Any]:
    """Small valid sizes, and invalid ones (never a valid size that allocates much)."""
    return st.one_of(
        st.integers(1, 12),
        st.integers(1, 12),
        st.integers(1, 12).map(np.int32),
        st.integers(1, 12).map(float),
        st.sampled_from(
            [0, -1, -(2**31), 32767, 40000, 2**31, 2**63, 10**400, 2.5, 4.0000001, math.nan]
        ),
        weird(),
    )


@functools.cache
def counts() -> st.SearchStrategy[Any]:
    """Small non-negative counts (iterations, views, seeds, indices) and hostile ones."""
    return st.one_of(
        st.integers(0, 5), st.integers(0, 5), st.sampled_from([-1, 2**63, 10**400]), weird()
    )


# -- arrays --------------------------------------------------------------------------------

_FLOAT_DTYPES = (np.float64, np.float32, np.float16)
_OTHER_DTYPES = (np.int64, np.int8, np.uint8, np.bool_, np.complex128, object)


@st.composite
def mangled(draw: st.DrawFn, array: np.ndarray) -> Any:
    """``array`` as it may arrive: itself, a list, a strided/reversed/Fortran/read-only copy."""
    how = draw(
        st.sampled_from(
            [
                "same",
                "same",
                "list",
                "strided",
                "reversed",
                "fortran",
                "readonly",
                "dtype",
                "masked",
            ]
        )
    )
    if how == "masked":  # refused by every array argument (pfields._checks.as_float_array)
        mask = np.zeros(array.shape, bool)
        if array.size and draw(st.booleans()):
            mask.flat[0] = True
        return np.ma.masked_array(array, mask=mask)
    if how == "list":
        return array.tolist()
    if how == "strided":
        big = np.repeat(array[None], 2, axis=0) if array.ndim else np.stack([array, array])
        return big[::2][0] if array.ndim else big[0]
    if how == "reversed" and array.ndim:
        return array[::-1][::-1] if array.shape[0] < 2 else np.flip(np.flip(array, 0).copy(), 0)
    if how == "fortran" and array.ndim >= 2:
        return np.asfortranarray(array)
    if how == "readonly":
        out = array.copy()
        out.setflags(write=False)
        return out
    if how == "dtype":
        dtype = draw(st.sampled_from(_FLOAT_DTYPES + _OTHER_DTYPES))
        with np.errstate(all="ignore"):
            try:
                return array.astype(dtype)
            except (TypeError, ValueError, OverflowError):
                return array
    return array


def _values(dtype: Any) -> st.SearchStrategy[Any]:
    return st.one_of(
        floats_in(-3.0, 3.0),
        floats_in(-1e3, 1e3),
        st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, 1e-30, math.nan, math.inf, -math.inf]),
    )


@st.composite
def float_arrays(
    draw: st.DrawFn, shape: tuple[int, ...] | None = None, last: int | None = None
) -> np.ndarray:
    """Float64 arrays of ``shape`` (or a random small shape ending in ``last``)."""
    if shape is None:
        lead = draw(st.lists(st.integers(0, 4), min_size=0, max_size=3))
        shape = (*lead, last) if last is not None else tuple(lead)
    n = int(np.prod(shape)) if shape else 1
    data = draw(st.lists(_values(np.float64), min_size=n, max_size=n))
    return np.array(data, dtype=np.float64).reshape(shape)


@functools.cache
def arrays(last: int | None = None) -> st.SearchStrategy[Any]:
    """Arrays ``(..., last)`` (sometimes of another shape), mangled, or hostile values."""
    return st.one_of(
        float_arrays(last=last).flatmap(mangled),
        float_arrays(last=last).flatmap(mangled),
        float_arrays(last=draw_other(last)).flatmap(mangled),
        weird(),
    )


def draw_other(last: int | None) -> int | None:
    return None if last is None else (last + 1)


# -- pfields objects -----------------------------------------------------------------------


def _intrinsic_fields(cls: type[IntrinsicCamera]) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


@functools.cache
@st.composite
def extreme_intrinsic(draw: st.DrawFn, cls: type[IntrinsicCamera]) -> dict[str, Any]:
    """Keyword arguments for ``cls`` spanning the whole float range (often outside the domain)."""
    width = draw(st.integers(1, 8))
    height = draw(st.integers(1, 8))
    exponent = st.floats(-12, 15)
    values: dict[str, Any] = {"width": width, "height": height}
    for name in ("fx", "fy"):
        values[name] = draw(
            st.one_of(
                exponent.map(lambda e: 10.0**e),
                floats_in(0.1, 100.0),
                any_float(),
            )
        )
    for name, size in (("cx", width), ("cy", height)):
        values[name] = draw(
            st.one_of(
                floats_in(-2.0 * size, 3.0 * size),
                st.tuples(st.sampled_from([-1.0, 1.0]), exponent).map(
                    lambda t: t[0] * 10.0 ** t[1]
                ),
                any_float(),
            )
        )
    for p in cls.parameters:
        low = p.low if math.isfinite(p.low) else -1e6
        high = p.high if math.isfinite(p.high) else 1e6
        values[p.name] = draw(
            st.one_of(
                floats_in(*p.typical) if p.typical[0] < p.typical[1] else st.just(p.default),
                floats_in(low, high),
                st.sampled_from([p.low, p.high, p.default]),
                any_float(),
            )
        )
    values["roll"] = draw(st.one_of(floats_in(-7.0, 7.0), any_float()))
    values["pitch"] = draw(st.one_of(floats_in(-1.6, 1.6), any_float()))
    known = set(_intrinsic_fields(cls))
    return {k: v for k, v in values.items() if k in known}


@functools.cache
def realistic_cameras(max_size: int = 10) -> st.SearchStrategy[pf.Camera]:
    """Cameras of every registered model in their realistic range (pfields.testing)."""
    from pfields.testing import cameras, drawable_models

    return cameras(models=(*drawable_models(), "warped"), max_size=max_size)


@functools.cache
@st.composite
def domain_cameras(draw: st.DrawFn, model: str | None = None) -> pf.Camera:
    """A camera of a registered model anywhere in its domain (extreme parameters included)."""
    name = draw(st.sampled_from(sorted(MODELS))) if model is None else model
    cls = MODELS[name]
    if cls is Warped:
        base = draw(domain_cameras(draw(st.sampled_from(intrinsic_models()))))
        return draw(warped_of(base))
    assert issubclass(cls, IntrinsicCamera), f"add a strategy for model {name!r}"
    for _ in range(20):
        kwargs = draw(extreme_intrinsic(cls))
        camera = quietly(lambda: cls(**kwargs), lambda: None)  # noqa: B023
        if camera is not None:
            return camera
    return cls.from_fov(draw(st.integers(1, 8)), draw(st.integers(1, 8)), 1.0)


def intrinsic_models() -> list[str]:
    return sorted(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))


@st.composite
def warped_of(draw: st.DrawFn, base: pf.Camera) -> pf.Camera:
    """``base`` through a homography (mild or wild), or ``base`` when it is refused."""
    w, h = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    entries = draw(
        st.one_of(
            st.lists(floats_in(-0.2, 0.2), min_size=9, max_size=9).map(
                lambda e: (
                    np.eye(3)
                    + np.array(e).reshape(3, 3) * [[1, 1, w], [1, 1, h], [1 / w, 1 / h, 1]]
                )
            ),
            st.lists(floats_in(-1e3, 1e3), min_size=9, max_size=9).map(
                lambda e: np.array(e).reshape(3, 3)
            ),
            st.tuples(st.floats(-60, 60), st.just(0)).map(lambda t: np.eye(3) * 10.0 ** t[0]),
        )
    )
    return quietly(lambda: Warped(base, entries, w, h), lambda: base)


@functools.cache
def cameras_any() -> st.SearchStrategy[Any]:
    """Realistic cameras, extreme-domain cameras, and things that are not cameras."""
    return st.one_of(realistic_cameras(), realistic_cameras(), domain_cameras(), weird())


@functools.cache
@st.composite
def fields_valid(draw: st.DrawFn) -> pf.PerspectiveField:
    """Fields pfields makes: of cameras, random ones, views, float32, points, batches, 0-d."""
    kind = draw(st.sampled_from(["camera", "camera", "random", "view", "points", "batch", "zero"]))
    if kind in ("camera", "view", "batch"):
        cam = draw(st.one_of(realistic_cameras(), domain_cameras()))
        if cam.width * cam.height > 400:
            cam = pf.Pinhole.from_fov(8, 6, 1.0)
        dtype = draw(st.sampled_from([np.float64, np.float32]))
        field = quietly(
            lambda: _checked(pf.perspective_field(cam, dtype=dtype)),
            lambda: pf.perspective_field(pf.Pinhole.from_fov(5, 4, 1.0), dtype=dtype),
        )
        if kind == "view":
            index = draw(st.sampled_from([np.s_[::-1], np.s_[:, ::2], np.s_[1:], np.s_[..., ::-1]]))
            sub = field[index]
            field = sub if min(sub.shape, default=0) > 0 else field
        if kind == "batch":
            field = pf.PerspectiveField(
                np.stack([field.up, field.up[::-1]]),
                np.stack([field.latitude, field.latitude[::-1]]),
                np.stack([field.valid, field.valid[::-1]]),
            )
        return field
    if kind == "points":
        n = draw(st.integers(0, 6))
        shape: tuple[int, ...] = (n,)
    elif kind == "zero":
        shape = ()
    else:
        shape = (draw(st.integers(1, 6)), draw(st.integers(1, 6)))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    angle = rng.uniform(-math.pi, math.pi, shape)
    up = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    latitude = rng.uniform(-math.pi / 2, math.pi / 2, shape)
    valid = rng.random(shape) > draw(st.sampled_from([0.0, 0.3, 1.0]))
    dtype = draw(st.sampled_from([np.float64, np.float32]))
    return quietly(
        lambda: _checked(pf.PerspectiveField(up, latitude, np.asarray(valid)).astype(dtype)),
        lambda: pf.perspective_field(pf.Pinhole.from_fov(3, 2, 1.0), dtype=dtype),
    )


def _checked(field: pf.PerspectiveField) -> pf.PerspectiveField:
    from harness import field_problems

    if field_problems(field):
        raise ValueError("a broken field (the fuzz of perspective_field reports it)")
    return field


@functools.cache
def fields_any() -> st.SearchStrategy[Any]:
    return st.one_of(fields_valid(), fields_valid(), fields_valid(), weird())


@functools.cache
@st.composite
def images_valid(draw: st.DrawFn, shape: tuple[int, ...] | None = None) -> np.ndarray:
    if shape is None:
        h, w = draw(st.integers(1, 10)), draw(st.integers(1, 10))
        shape = draw(st.sampled_from([(h, w), (h, w, 1), (h, w, 3), (h, w, 4), (h, w, 5)]))
    dtype = draw(st.sampled_from([np.uint8, np.uint16, np.float32, np.float64]))
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    if np.dtype(dtype).kind == "u":
        image = rng.integers(0, np.iinfo(dtype).max, size=shape, dtype=dtype)
    else:
        image = rng.random(shape).astype(dtype)
        if draw(st.booleans()):
            image.flat[0] = draw(st.sampled_from([np.nan, np.inf, -np.inf, 1e30, -5.0]))
    return image


@functools.cache
def images_any() -> st.SearchStrategy[Any]:
    hostile = st.sampled_from(
        [
            np.zeros((0, 4), np.uint8),
            np.zeros((4, 0, 3), np.uint8),
            np.zeros((4, 4, 0), np.uint8),
            np.zeros((2, 2, 2, 2), np.uint8),
            np.zeros(5, np.uint8),
            np.zeros((3, 3), bool),
            np.zeros((3, 3), np.float16),
            np.zeros((3, 3), np.int64),
            np.zeros((3, 3), np.complex64),
            np.zeros((3, 3, 600), np.uint8),
            np.zeros((1, 40000), np.uint8),
        ]
    )
    return st.one_of(
        images_valid().flatmap(mangled), images_valid(), images_valid(), hostile, weird()
    )


@functools.cache
def rngs() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.none(),
        st.integers(0, 2**32),
        st.just(np.random.default_rng(0)),
        st.sampled_from([-1, 2**200, 1.5, "seed", True, np.random.RandomState(0)]),
    )


@functools.cache
def transforms_any() -> st.SearchStrategy[Any]:
    from pfields import transforms as tr
    from pfields.testing import transforms

    unbound = st.sampled_from(
        [tr.HFlip(), tr.VFlip(), tr.Rot90(1), tr.Resize(3, 2), tr.Rotate(0.3)]
    )
    return st.one_of(transforms(), unbound, weird())


@functools.cache
def choices(*names: str) -> st.SearchStrategy[Any]:
    """One of the valid names, or a hostile value."""
    return st.one_of(st.sampled_from(names), st.sampled_from(names), weird())


# -- paths ---------------------------------------------------------------------------------


@dataclasses.dataclass
class Files:
    """A folder of files the fuzz suite points paths at (made once per session)."""

    root: Path
    field: Path
    field_camera: Path
    image: Path
    junk: Path
    folder: Path

    @classmethod
    def make(cls, root: Path) -> Files:
        cam = pf.Pinhole.from_fov(6, 4, 1.0, roll=0.1)
        field = pf.perspective_field(cam)
        folder = root / "folder"
        folder.mkdir(exist_ok=True)
        (folder / "a.npz").write_bytes(b"")
        junk = root / "junk.npz"
        junk.write_bytes(b"PK\x03\x04 not really a zip")
        image = root / "image.png"
        pf.write_image(image, np.zeros((4, 6, 3), np.uint8))
        return cls(
            root=root,
            field=pf.save_field(root / "field.npz", field),
            field_camera=pf.save_field(root / "field_camera.npz", field, camera=cam),
            image=image,
            junk=junk,
            folder=folder,
        )


FILES: list[Files] = []


@functools.cache
def paths() -> st.SearchStrategy[Any]:
    """Existing files and folders, missing ones, odd names, and non-paths."""

    def pick(index: int) -> Any:
        files = FILES[0]
        options: list[Any] = [
            files.field,
            files.field_camera,
            str(files.field),
            files.image,
            files.junk,
            files.folder,
            files.root / "missing.npz",
            files.root / "missing" / "deep.npz",
            files.root / "out.npz",
            files.root / "out.png",
            files.root / "out",
            files.root / ("x" * 300 + ".npz"),
            "",
            ".",
            "out.jpg",
            "\x00bad",
            None,
            3,
            b"bytes.npz",
        ]
        return options[index % len(options)]

    return st.integers(0, 10**6).map(pick)


# -- the argument table --------------------------------------------------------------------

#: Argument name → strategy. A new public function whose parameters use these names is
#: fuzzed with meaningful values without any change here; other names get ``weird()``
#: and generic arrays.
ANGLES = ("roll", "pitch", "yaw", "angle", "vfov", "general_vfov")
DEGREES = (
    "roll_deg",
    "pitch_deg",
    "vfov_deg",
    "general_vfov_deg",
    "threshold_deg",
    "noise_deg",
    "in_rot_deg",
    "u_deg",
    "v_deg",
    "fov_deg",
)
PIXELS = ("fx", "fy", "cx", "cy", "sigma_px", "step", "spacing", "length", "font_scale")
UNITS = (
    "up_weight",
    "overlay_alpha",
    "outlier_fraction",
    "background_probability",
    "margin",
    "rel_cx",
    "rel_cy",
    "rel_focal",
    "xi",
)
SIZES = ("width", "height", "gap", "thickness", "columns", "grid_size")
COUNTS = (
    "n",
    "k",
    "x0",
    "y0",
    "index",
    "seed",
    "views_per_panorama",
    "max_iterations",
    "workers",
    "count",
)
CAMERAS = ("camera", "pred_camera", "gt_camera", "base", "initial")
FIELDS = ("field", "a", "b", "background_field")
IMAGES = ("image", "panorama", "rgb")
POINTS_2 = ("xy", "source", "target", "gravity")
POINTS_3 = ("points_3d", "up", "vec3d", "vector")
PATHS = ("path", "pred", "gt", "mask_dir", "panorama_dir", "out_dir")


def strategy_for(name: str, default: Any) -> st.SearchStrategy[Any]:
    """The strategy of an argument called ``name`` (its default sometimes)."""
    chosen = _table().get(name, _table()[""])
    if default is _NO_DEFAULT:
        return chosen
    return st.one_of(st.just(default), chosen)


@functools.cache
def _table() -> dict[str, st.SearchStrategy[Any]]:
    """Argument name → strategy (built once: hypothesis validates each new strategy)."""
    from pfields.cameras import MODELS as models

    table: dict[str, st.SearchStrategy[Any]] = {
        **dict.fromkeys(ANGLES, number(-3.5, 3.5)),
        **dict.fromkeys(DEGREES, number(-200.0, 200.0)),
        **dict.fromkeys(PIXELS, number(-10.0, 50.0)),
        **dict.fromkeys(UNITS, number(-0.5, 1.5)),
        **dict.fromkeys(SIZES, sizes()),
        **dict.fromkeys(COUNTS, counts()),
        **dict.fromkeys(CAMERAS, cameras_any()),
        **dict.fromkeys(FIELDS, fields_any()),
        **dict.fromkeys(IMAGES, images_any()),
        **dict.fromkeys(POINTS_2, arrays(2)),
        **dict.fromkeys(POINTS_3, arrays(3)),
        **dict.fromkeys(PATHS, paths()),
        "rng": rngs(),
        "model": choices(*models),
        "method": choices("auto", "closed_form", "finite_difference"),
        "dtype": choices(np.float64, np.float32, "float32", np.float16, np.int32),
        "field_dtype": choices("float32", "float64"),
        "protocol": choices("paper", "pooled", "evaluator"),
        "interpolation": choices("nearest", "linear", "cubic", "area", "lanczos"),
        "border": choices("constant", "replicate", "reflect", "reflect101", "wrap"),
        "loss": choices("linear", "huber", "soft_l1", "cauchy", "arctan"),
        "preset": choices("training", "paper", "test"),
        "mask": st.one_of(st.none(), arrays(None).map(_as_mask), weird()),
        "valid": st.one_of(st.none(), arrays(None).map(_as_mask), weird()),
        "weights": st.one_of(st.none(), arrays(None), weird()),
        "latitude": arrays(None),
        "latitude_deg": arrays(None),
        "matrix": homographies_any(),
        "homography": homographies_any(),
        "segments": arrays(2),
        "transform": transforms_any(),
        "transforms": st.one_of(st.lists(transforms_any(), max_size=3), weird()),
        "box": boxes(),
        "size": st.one_of(st.tuples(sizes(), sizes()), weird()),
        "input_size": st.one_of(st.none(), st.tuples(sizes(), sizes()), weird()),
        "panorama_shape": st.one_of(
            st.tuples(sizes(), sizes()), st.tuples(sizes(), sizes(), sizes()), weird()
        ),
        "out_hw": st.one_of(st.tuples(sizes(), sizes()), weird()),
        "center": st.one_of(st.none(), st.tuples(number(-10, 10), number(-10, 10)), weird()),
        "scale": st.one_of(st.tuples(number(0, 0.3), number(0, 0.3)), weird()),
        "color": st.one_of(st.tuples(counts(), counts(), counts()), weird()),
        "contour_color": st.one_of(st.tuples(counts(), counts(), counts()), weird()),
        "background": st.one_of(st.tuples(counts(), counts(), counts()), weird()),
        "rotations_deg": st.one_of(st.lists(number(-90, 90), max_size=3), weird()),
        "contour_levels_deg": st.one_of(st.lists(number(-90, 90), max_size=3), weird()),
        "sprite_fields": st.one_of(st.lists(fields_any(), max_size=2), weird()),
        "images": st.one_of(st.lists(images_any(), max_size=3), weird()),
        "labels": st.one_of(st.none(), st.lists(st.text(max_size=5), max_size=3), weird()),
        "errors": st.one_of(st.lists(field_errors(), max_size=3), weird()),
        "data": st.one_of(camera_dicts(), weird()),
        "metadata": st.one_of(st.none(), metadata(), weird()),
        "estimate": st.one_of(
            st.none(), st.lists(st.sampled_from(["xi", "cx", "fx", "k"]), max_size=2), weird()
        ),
        "parameter_ranges": st.one_of(st.none(), st.just({"xi": (0.0, 1.0)}), weird()),
        "roll_range": ranges(),
        "pitch_range": ranges(),
        "vfov_range": ranges(),
        "principal_point_range": ranges(),
        "window": st.one_of(st.tuples(number(0, 1.2), number(0, 1.2)), weird()),
        "grid": st.one_of(st.tuples(counts(), counts()), weird()),
        "predict": predictors(),
        "camera_or_field": st.one_of(cameras_any(), fields_any()),
        "config": dataset_configs(),
        "fill": st.one_of(st.none(), number(-1, 300)),
        "max_pixels": st.one_of(st.none(), counts(), st.integers(1, 200)),
        "progress": st.just(False),
        "stream": st.none(),
        "name": choices("camera", "field", "x"),
        "panorama_name": choices("p.jpg", "", "a/b"),
        "panorama_file": choices("p.jpg", "", "a/b"),
        "value": st.one_of(cameras_any(), fields_any()),
        "items": st.one_of(st.lists(paths(), max_size=3), weird()),
        "paths": st.one_of(st.lists(paths(), max_size=3), weird()),
        "report": st.just(lambda line: None),
        "": st.one_of(weird(), arrays(None), number(-10, 10)),
    }
    return table


class _NoDefault:
    def __repr__(self) -> str:
        return "<no default>"


_NO_DEFAULT: Any = _NoDefault()
NO_DEFAULT = _NO_DEFAULT


def _as_mask(value: Any) -> Any:
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        with np.errstate(invalid="ignore"):
            return value > 0
    return value


@functools.cache
def homographies_any() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.lists(floats_in(-0.2, 0.2), min_size=9, max_size=9).map(
            lambda e: np.eye(3) + np.array(e).reshape(3, 3)
        ),
        st.tuples(st.floats(-300, 300), st.sampled_from([1.0, -1.0])).map(
            lambda t: t[1] * np.eye(3) * 10.0 ** (t[0] % 600 - 300)
        ),
        float_arrays(shape=(3, 3)).flatmap(mangled),
        st.sampled_from([np.zeros((3, 3)), np.ones((3, 3)), np.diag([1.0, 1.0, 0.0]), np.eye(4)]),
        weird(),
    )


@functools.cache
def boxes() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.tuples(counts(), counts(), sizes(), sizes()),
        st.tuples(st.integers(0, 4), st.integers(0, 4), st.integers(1, 6), st.integers(1, 6)),
        weird(),
    )


@functools.cache
def ranges() -> st.SearchStrategy[Any]:
    return st.one_of(st.tuples(number(-2, 2), number(-2, 2)), weird())


@functools.cache
def field_errors() -> st.SearchStrategy[Any]:
    @st.composite
    def build(draw: st.DrawFn) -> Any:
        a = draw(fields_valid())
        b = draw(fields_valid())
        return quietly(lambda: pf.field_errors(a, b), lambda: None)

    return build()


@functools.cache
def camera_dicts() -> st.SearchStrategy[Any]:
    return st.one_of(
        realistic_cameras().map(pf.dict_from_camera),
        realistic_cameras().map(pf.dict_from_camera).map(lambda d: {**d, "fx": math.nan}),
        st.just({"model": "warped", "base": None, "homography": [[1]], "width": 1, "height": 1}),
        st.just({"model": "pinhole"}),
        st.dictionaries(st.text(max_size=3), weird(), max_size=3),
    )


@functools.cache
def metadata() -> st.SearchStrategy[Any]:
    leaves = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=4))
    return st.recursive(
        leaves,
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c, max_size=3),
        max_leaves=10,
    )


@functools.cache
def predictors() -> st.SearchStrategy[Callable[..., Any]]:
    def good(image: Any) -> Any:
        h, w = np.asarray(image).shape[:2]
        return pf.perspective_field(pf.Pinhole.from_fov(w, h, 1.0))

    def wrong_shape(image: Any) -> Any:
        return pf.perspective_field(pf.Pinhole.from_fov(3, 2, 1.0))

    def not_a_field(image: Any) -> Any:
        return np.zeros(3)

    return st.sampled_from([good, good, wrong_shape, not_a_field, None, 3])


@functools.cache
def dataset_configs() -> st.SearchStrategy[Any]:
    from pfields.dataset import DatasetConfig

    @st.composite
    def build(draw: st.DrawFn) -> Any:
        views, width, height = (
            draw(st.integers(1, 2)),
            draw(st.integers(2, 8)),
            draw(st.integers(2, 8)),
        )
        return quietly(
            lambda: DatasetConfig(views_per_panorama=views, width=width, height=height),
            lambda: None,
        )

    return st.one_of(build(), weird())
