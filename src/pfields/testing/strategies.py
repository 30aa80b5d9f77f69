"""Hypothesis strategies for cameras and fields (small sizes, shrinking to simple cases)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from hypothesis import reject
from hypothesis import strategies as st

from ..cameras import MODELS, Camera, IntrinsicCamera, Warped
from ..errors import InvalidInputError
from ..fields import PerspectiveField, perspective_field

__all__ = [
    "TRANSFORM_KINDS",
    "WARPED",
    "TransformFactory",
    "cameras",
    "crops",
    "drawable_models",
    "fields",
    "homographies",
    "transforms",
]

#: The name [`cameras`][pfields.testing.strategies.cameras] takes for "a registered model seen
#: through a mild homography".
WARPED = Warped.model


def drawable_models() -> tuple[str, ...]:
    """Registered models ``cameras`` draws by default (those built from a field of view)."""
    return tuple(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))


def _range(name: str, value: tuple[float, float]) -> tuple[float, float]:
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise InvalidInputError(f"{name} must be a finite (low, high) with low ≤ high; got {value}")
    return low, high


def _angle(low: float, high: float) -> st.SearchStrategy[float]:
    """Angles in [low, high] that shrink toward 0 (or the nearest end).

    Magnitudes below 1e-12 rad are drawn as 0 (or the end nearest 0): such angles are
    float noise (a tiny non-zero pitch puts the vertical vanishing point ~1e12 focal
    lengths away).
    """
    zero = min(max(0.0, low), high)
    return st.floats(low, high, allow_nan=False, allow_infinity=False).map(
        lambda a: zero if abs(a) < 1e-12 and low <= zero <= high else a
    )


@st.composite
def _camera(
    draw: st.DrawFn,
    models: Sequence[str],
    min_size: int,
    max_size: int,
    roll: tuple[float, float],
    pitch: tuple[float, float],
    vfov: tuple[float, float],
    principal_point: tuple[float, float],
    parameters: Mapping[str, tuple[float, float]],
) -> Camera:
    model = draw(st.sampled_from(list(models)))
    warped = model == WARPED
    if warped:
        model = draw(
            st.sampled_from(
                [m for m in drawable_models() if m in models] or list(drawable_models())
            )
        )
    cls = MODELS[model]
    assert issubclass(cls, IntrinsicCamera)
    width = draw(st.integers(min_size, max_size))
    height = draw(st.integers(min_size, max_size))
    r = draw(_angle(*roll))
    p = draw(_angle(*pitch))
    v = draw(_angle(*vfov))
    dx = draw(_angle(*principal_point)) * width
    dy = draw(_angle(*principal_point)) * height
    cx, cy = width / 2 + dx, height / 2 + dy
    own = {q.name: draw(_angle(*parameters.get(q.name, q.typical))) for q in cls.parameters}
    try:
        camera: Camera = cls.sample(width, height, vfov=v, roll=r, pitch=p, cx=cx, cy=cy, **own)
    except InvalidInputError:
        reject()  # a field of view the model cannot reach with these parameters
    if warped:
        # A mild homography of the same size (shrinks to the identity).
        small = st.floats(-0.1, 0.1, allow_nan=False)
        a, b, c, d = (draw(small) for _ in range(4))
        tx, ty = draw(small) * width, draw(small) * height
        gx, gy = draw(small) / width, draw(small) / height
        matrix = np.array([[1 + a, b, tx], [c, 1 + d, ty], [gx, gy, 1.0]])
        camera = Warped(camera, matrix, width, height)
    return camera


def cameras(
    models: Sequence[str] | None = None,
    *,
    min_size: int = 2,
    max_size: int = 48,
    roll: tuple[float, float] = (-math.pi, math.pi),
    pitch: tuple[float, float] = (-math.pi / 2 * 0.95, math.pi / 2 * 0.95),
    vfov: tuple[float, float] = (math.radians(20), math.radians(120)),
    principal_point: tuple[float, float] = (-0.3, 0.3),
    parameters: Mapping[str, tuple[float, float]] | None = None,
) -> st.SearchStrategy[Camera]:
    """Random cameras of the given registered models.

    Parameters
    ----------
    models : sequence of str, optional
        Model names (``pfields.cameras.MODELS``) to draw from (shrinks toward the
        first); default every registered model built from a field of view
        ([`drawable_models`][pfields.testing.strategies.drawable_models]). ``"warped"`` draws one of
        the listed (or, alone, of
        every) such model through a mild homography of the same size (``pfields.Warped``).
    min_size, max_size : int
        Range of width and height in pixels.
    roll, pitch, vfov : (float, float)
        Ranges in radians. ``vfov`` is the centred vertical field of view
        ([`pfields.IntrinsicCamera.sample`][pfields.cameras.IntrinsicCamera.sample]; an
        equirectangular view may be made
        narrower so that it spans at most 360° of longitude with square pixels).
    principal_point : (float, float)
        Offset of the principal point from the image centre, as a fraction of the size.
    parameters : mapping of str to (float, float), optional
        Ranges of the models' own parameters by name (e.g. ``{"xi": (0.0, 1.5)}``);
        default each parameter's ``typical`` range.

    Returns
    -------
    SearchStrategy[Camera]
        Shrinks toward small, level, centred cameras of the first model: with the
        defaults, ``Pinhole.from_fov(2, 2, 1.0)`` (hypothesis' simplest float in the
        vfov range is 1 radian; own parameters shrink toward 0 or the end of their
        range nearest it).
    """
    names = tuple(drawable_models() if models is None else models)
    allowed = (*drawable_models(), WARPED)
    unknown = [m for m in names if m not in allowed]
    if unknown or not names:
        raise InvalidInputError(f"models must be a non-empty subset of {allowed}; got {models!r}")
    if not 1 <= min_size <= max_size:
        raise InvalidInputError(f"need 1 ≤ min_size ≤ max_size; got {min_size}, {max_size}")
    ranges = {k: _range(f"parameters[{k!r}]", v) for k, v in (parameters or {}).items()}
    return _camera(
        names,
        min_size,
        max_size,
        _range("roll", roll),
        _range("pitch", pitch),
        _range("vfov", vfov),
        _range("principal_point", principal_point),
        ranges,
    )


@st.composite
def _field(
    draw: st.DrawFn,
    camera_strategy: st.SearchStrategy[Camera],
    noise_deg: float,
    invalid_fraction: float,
) -> PerspectiveField:
    cam = draw(camera_strategy)
    field = perspective_field(cam)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    angle = rng.normal(0.0, math.radians(noise_deg), field.shape) if noise_deg else 0.0
    c, s = np.cos(angle), np.sin(angle)
    ux, uy = field.up[..., 0], field.up[..., 1]
    up = np.stack([c * ux - s * uy, s * ux + c * uy], axis=-1)
    latitude = field.latitude
    if noise_deg:
        latitude = np.clip(
            latitude + rng.normal(0.0, math.radians(noise_deg), field.shape),
            -math.pi / 2,
            math.pi / 2,
        )
    valid = field.valid & (rng.random(field.shape) >= invalid_fraction)
    return PerspectiveField(
        np.where(valid[..., None], up, np.nan), np.where(valid, latitude, np.nan), valid
    )


def fields(
    camera_strategy: st.SearchStrategy[Camera] | None = None,
    *,
    noise_deg: float = 0.0,
    invalid_fraction: float = 0.0,
) -> st.SearchStrategy[PerspectiveField]:
    """Fields of random cameras, optionally with angular noise and invalid pixels.

    Parameters
    ----------
    camera_strategy : SearchStrategy[Camera], optional
        Default [`cameras`][pfields.testing.strategies.cameras].
    noise_deg : float
        Standard deviation in degrees of the Gaussian noise added to each up vector's
        angle and to each latitude (clipped to ``[-90°, 90°]``).
    invalid_fraction : float
        Probability in ``[0, 1)`` that a pixel is marked invalid.
    """
    if not (math.isfinite(noise_deg) and noise_deg >= 0):
        raise InvalidInputError(f"noise_deg must be ≥ 0; got {noise_deg}")
    if not 0 <= invalid_fraction < 1:
        raise InvalidInputError(f"invalid_fraction must lie in [0, 1); got {invalid_fraction}")
    strategy = cameras() if camera_strategy is None else camera_strategy
    return _field(strategy, float(noise_deg), float(invalid_fraction))


# -- boxes, homographies and transforms --------------------------------------------------


def _size(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InvalidInputError(f"{name} must be a positive int (pixels); got {value!r}")
    return value


@st.composite
def _crop(draw: st.DrawFn, width: int, height: int, min_size: int) -> tuple[int, int, int, int]:
    w = width - draw(st.integers(0, width - min_size))
    h = height - draw(st.integers(0, height - min_size))
    x0 = draw(st.integers(0, width - w))
    y0 = draw(st.integers(0, height - h))
    return (x0, y0, w, h)


def crops(width: int, height: int, *, min_size: int = 1) -> st.SearchStrategy[tuple[int, ...]]:
    """Crop boxes ``(x0, y0, w, h)`` inside a ``width × height`` image.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    min_size : int, optional
        Smallest box width and height in pixels (at most the image size).

    Returns
    -------
    SearchStrategy[tuple[int, int, int, int]]
        Whole-pixel boxes with ``0 ≤ x0``, ``x0 + w ≤ width`` (same in y), ready for
        ``pfields.transforms.Crop(*box)``. Shrinks toward the whole image
        ``(0, 0, width, height)``.
    """
    w, h = _size("width", width), _size("height", height)
    if (
        isinstance(min_size, bool)
        or not isinstance(min_size, int)
        or not 1 <= min_size <= min(w, h)
    ):
        raise InvalidInputError(
            f"min_size must be an int in [1, {min(w, h)}] for a {w}×{h} image; got {min_size!r}"
        )
    return _crop(w, h, min_size)


def _corner_homography(width: int, height: int, offsets: Sequence[float]) -> np.ndarray:
    """The homography moving the image corners by ``offsets`` (fractions of the size)."""
    from ..transforms import homography_from_points

    size = np.array([width, height], dtype=np.float64)
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    moved = unit + np.asarray(offsets, dtype=np.float64).reshape(4, 2)
    return homography_from_points(unit * size, moved * size)


def homographies(
    width: int, height: int, *, strength: float = 0.2
) -> st.SearchStrategy[np.ndarray]:
    """Homographies that move each image corner by at most ``strength`` of the size.

    Parameters
    ----------
    width, height : int
        Image size in pixels (of both the input and the output of the map).
    strength : float, optional
        Largest corner displacement as a fraction of the width (in x) and height (in y),
        in ``[0, 0.25]``; up to 0.25 the moved corners always form a convex
        quadrilateral, so the map keeps orientation over the whole image.

    Returns
    -------
    SearchStrategy[ndarray of shape (3, 3)]
        Input-to-output pixel maps (pfields convention), for
        ``pfields.transforms.Homography(H, width, height)``. Shrinks toward the
        identity.
    """
    w, h = _size("width", width), _size("height", height)
    if not (isinstance(strength, int | float) and 0 <= strength <= 0.25):
        raise InvalidInputError(f"strength must lie in [0, 0.25]; got {strength!r}")
    offset = st.floats(-float(strength), float(strength), allow_nan=False)
    return st.lists(offset, min_size=8, max_size=8).map(lambda o: _corner_homography(w, h, o))


#: Transform kinds [`transforms`][pfields.testing.strategies.transforms] draws from ("compose": a
#: sequence of the others).
TRANSFORM_KINDS = (
    "crop",
    "hflip",
    "vflip",
    "rot90",
    "resize",
    "rotate",
    "homography",
    "compose",
)
_EXACT_KINDS = ("crop", "hflip", "vflip", "rot90")


class TransformFactory:
    """A transform described relative to the image size, built by calling it.

    ``factory(width, height)`` returns the
    [`pfields.transforms.Transform`][pfields.transforms.Transform] bound
    to that input size. [`transforms`][pfields.testing.strategies.transforms] draws these when no
    size is given, so a
    transform and a camera can be drawn independently;
    [`assert_equivariant`][pfields.testing.assert_equivariant] accepts them.

    Parameters
    ----------
    steps : tuple of (str, tuple of float)
        ``(kind, parameters)`` in relative units (fractions of the size, radians).
    """

    __slots__ = ("steps",)

    def __init__(self, steps: Sequence[tuple[str, tuple[float, ...]]]):
        self.steps = tuple((str(k), tuple(float(v) for v in p)) for k, p in steps)

    @property
    def exact(self) -> bool:
        """True when every step moves pixels without interpolation."""
        return all(kind in _EXACT_KINDS for kind, _ in self.steps)

    def __call__(self, width: int, height: int) -> Any:
        """The transform for an input of ``width × height`` pixels."""
        from ..transforms import Compose

        size = (_size("width", width), _size("height", height))
        built = []
        for kind, params in self.steps:
            t = _build(kind, params, *size).bind(*size)
            built.append(t)
            size = t.output_size
        if len(built) == 1:
            return built[0]
        return Compose(built, input_size=(width, height))

    def __repr__(self) -> str:
        return f"TransformFactory({list(self.steps)!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TransformFactory) and other.steps == self.steps

    def __hash__(self) -> int:
        return hash(self.steps)


def _build(kind: str, p: tuple[float, ...], width: int, height: int) -> Any:
    from .. import transforms as tr

    if kind == "crop":
        w = width - round(p[2] * (width - 1))
        h = height - round(p[3] * (height - 1))
        return tr.Crop(round(p[0] * (width - w)), round(p[1] * (height - h)), w, h)
    if kind == "hflip":
        return tr.HFlip()
    if kind == "vflip":
        return tr.VFlip()
    if kind == "rot90":
        return tr.Rot90(int(p[0]))
    if kind == "resize":
        return tr.Resize(max(1, round(width * 2.0 ** p[0])), max(1, round(height * 2.0 ** p[1])))
    if kind == "rotate":
        centre = None
        if p[1] or p[2]:
            centre = (width * (0.5 + p[1]), height * (0.5 + p[2]))
        return tr.Rotate(p[0], centre)
    if kind == "homography":
        return tr.Homography(_corner_homography(width, height, p), width, height)
    raise InvalidInputError(f"unknown transform kind {kind!r}")


def _unit() -> st.SearchStrategy[float]:
    return st.floats(0.0, 1.0, allow_nan=False)


def _step(kind: str) -> st.SearchStrategy[tuple[str, tuple[float, ...]]]:
    params: st.SearchStrategy[tuple[float, ...]]
    if kind == "crop":
        # Fractions: x0, y0 of the free room; how much width and height to remove.
        params = st.tuples(_unit(), _unit(), st.floats(0.0, 0.75), st.floats(0.0, 0.75))
    elif kind in ("hflip", "vflip"):
        params = st.just(())
    elif kind == "rot90":
        params = st.tuples(st.integers(0, 3).map(float))
    elif kind == "resize":
        # log2 of the scale factors.
        params = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
    elif kind == "rotate":
        params = st.tuples(
            st.floats(-math.pi, math.pi), st.floats(-0.25, 0.25), st.floats(-0.25, 0.25)
        )
    else:
        params = st.tuples(*[st.floats(-0.15, 0.15)] * 8)
    return params.map(lambda ps: (kind, ps))


def transforms(
    kinds: Sequence[str] = TRANSFORM_KINDS,
    *,
    width: int | None = None,
    height: int | None = None,
    max_steps: int = 3,
) -> st.SearchStrategy[Any]:
    """Random transforms of the given kinds, including compositions.

    Parameters
    ----------
    kinds : sequence of str
        A non-empty subset of ``TRANSFORM_KINDS``: "crop", "hflip", "vflip",
        "rot90", "resize" (scale factors in ``[1/2, 2]``), "rotate" (any angle, centre
        within a quarter of the size of the image centre), "homography" (corners moved
        by up to 15 % of the size) and "compose" (2 to ``max_steps`` steps of the other
        listed kinds, or of all when "compose" is alone). Shrinks toward the first kind.
    width, height : int, optional
        Input size. Given: draws [`pfields.transforms.Transform`][pfields.transforms.Transform]
        objects bound to
        it. Omitted: draws [`TransformFactory`][pfields.testing.strategies.TransformFactory] objects
        — transforms described
        relative to the image size, built by ``factory(width, height)`` — so that a
        transform can be drawn independently of the camera it is applied to
        (``assert_equivariant(factory, camera)`` builds it for the camera's size).
    max_steps : int, optional
        Largest number of steps of a composition (≥ 2).

    Returns
    -------
    SearchStrategy
        Simplest example: the identity of the first kind (a full-image crop, a flip,
        ``Rot90(0)``, a resize to the same size, a rotation by 0, the identity
        homography); compositions shrink toward fewer steps (two at the least).
    """
    chosen = tuple(kinds)
    unknown = [k for k in chosen if k not in TRANSFORM_KINDS]
    if unknown or not chosen:
        raise InvalidInputError(
            f"kinds must be a non-empty subset of {TRANSFORM_KINDS}; got {kinds!r}"
        )
    if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 2:
        raise InvalidInputError(f"max_steps must be an int ≥ 2; got {max_steps!r}")
    if (width is None) != (height is None):
        raise InvalidInputError("give both width and height, or neither")
    simple = [k for k in chosen if k != "compose"] or [k for k in TRANSFORM_KINDS if k != "compose"]
    step_strategy = st.one_of(*[_step(k) for k in simple])
    options = []
    for kind in chosen:
        if kind == "compose":
            options.append(st.lists(step_strategy, min_size=2, max_size=max_steps))
        else:
            options.append(_step(kind).map(lambda s: [s]))
    factories = st.one_of(*options).map(TransformFactory)
    if width is None or height is None:
        return factories
    w, h = _size("width", width), _size("height", height)
    return factories.map(lambda f: f(w, h))
