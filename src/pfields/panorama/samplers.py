"""Cameras drawn from the paper's distributions (or your own), for training data."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._checks import check_finite, check_rng, check_size
from ..cameras import MODELS, Camera, IntrinsicCamera, Pinhole, model_class
from ..errors import InvalidInputError, InvalidTypeError
from ..limits import MAX_CAMERAS

__all__ = ["FOLD_MARGIN", "PRESETS", "samplable_models", "sample_cameras"]

_DEG = math.pi / 180.0
#: Cameras are drawn with a vfov of at most this fraction of what their lens can see
#: (``max_vfov``, the fold of a distortion): beyond it no camera exists.
FOLD_MARGIN = 0.99

#: Camera distributions of the paper (radians): the training set and two test sets.
PRESETS: dict[str, dict[str, tuple[float, float]]] = {
    "training": {
        "roll_range": (-45 * _DEG, 45 * _DEG),
        "pitch_range": (-90 * _DEG, 90 * _DEG),
        "vfov_range": (30 * _DEG, 120 * _DEG),
    },
    "stanford2d3d": {
        "roll_range": (-45 * _DEG, 45 * _DEG),
        "pitch_range": (-50 * _DEG, 50 * _DEG),
        "vfov_range": (30 * _DEG, 120 * _DEG),
    },
    "tartanair": {
        "roll_range": (-20 * _DEG, 20 * _DEG),
        "pitch_range": (-45 * _DEG, 30 * _DEG),
        "vfov_range": (74 * _DEG, 74 * _DEG),
    },
}


def samplable_models() -> tuple[str, ...]:
    """Registered models ``sample_cameras`` can draw (those built from a field of view)."""
    return tuple(n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera))


def _check_range(
    name: str, value: Sequence[float], low: float, high: float, *, open_low: bool = False
) -> tuple[float, float]:
    try:
        a, b = (check_finite(name, v) for v in value)
    except (TypeError, ValueError) as error:
        if isinstance(error, InvalidInputError | InvalidTypeError):
            raise
        raise InvalidInputError(f"{name} must be a (low, high) pair; got {value!r}") from error
    bad_low = a <= low if open_low else a < low
    if not (a <= b) or bad_low or b > high:
        bracket = "(" if open_low else "["
        raise InvalidInputError(
            f"{name} must be (low, high) with low ≤ high inside {bracket}{low:.6g}, {high:.6g}] "
            f"radians; got ({a:g}, {b:g})"
        )
    return a, b


def sample_cameras(
    n: int,
    rng: np.random.Generator | int | None = None,
    *,
    model: str = Pinhole.model,
    preset: str | None = None,
    width: int = 320,
    height: int = 320,
    roll_range: Sequence[float] | None = None,
    pitch_range: Sequence[float] | None = None,
    vfov_range: Sequence[float] | None = None,
    principal_point_range: Sequence[float] = (0.0, 0.0),
    parameter_ranges: Mapping[str, Sequence[float]] | None = None,
) -> list[Camera]:
    """Draw cameras from the paper's distributions (or your own), uniform in each parameter.

    Parameters
    ----------
    n : int
        Number of cameras, ``≥ 0``.
    rng : numpy.random.Generator or int or None, optional
        Random source (an int seeds ``numpy.random.default_rng``).
    model : str, optional
        A registered model built from a field of view
        ([`samplable_models`][pfields.panorama.samplers.samplable_models]:
        ``"pinhole"``, ``"unified"``, ``"equirectangular"``, ...). Cameras have square
        pixels and the drawn centred vfov
        ([`pfields.IntrinsicCamera.sample`][pfields.cameras.IntrinsicCamera.sample]; an
        equirectangular view spans ``vfov`` vertically, ``f = H / vfov``).
    preset : {"training", "stanford2d3d", "tartanair"}, optional
        The paper's distributions (``PRESETS``); default ``"training"``: roll
        U[−45°, 45°], pitch U[−90°, 90°], vfov U[30°, 120°]. ``"stanford2d3d"``: roll
        U[−45°, 45°], pitch U[−50°, 50°], vfov U[30°, 120°]. ``"tartanair"``: roll
        U[−20°, 20°], pitch U[−45°, 30°], vfov 74°. Explicit ranges override the preset.
    width, height : int, optional
        Image size in pixels.
    roll_range, pitch_range, vfov_range : (float, float), optional
        Uniform ranges in radians (``low == high`` fixes the value). Pitch must lie in
        ``[−π/2, π/2]`` and vfov in ``(0, π)``. Only cameras that exist are drawn: a
        lens that cannot see the range's top (a distortion's fold,
        ``max_vfov(parameters)`` ≤ the top) draws its vfov uniformly in
        ``[low, FOLD_MARGIN · max_vfov]`` instead (``FOLD_MARGIN`` = 0.99): draws below
        that bound are kept, those above it are mapped linearly into the range, so every
        camera drawn below the bound is the camera drawn before.
    principal_point_range : (float, float), optional
        Offset of the principal point from the image centre as a fraction of the size,
        drawn independently for x and y; default centred.
    parameter_ranges : mapping of str to (float, float), optional
        Ranges of the model's own parameters (e.g. ``{"xi": (0.0, 1.0)}`` for the unified
        model); default each parameter's ``typical`` range
        (``pfields.IntrinsicCamera.parameters``).

    Returns
    -------
    list of Camera
        ``n`` cameras; draws are made in blocks per parameter (roll, pitch, vfov, the
        principal point, then the model's own parameters in their declared order), so
        for a given generator state the result depends only on the arguments.

    Raises
    ------
    InvalidInputError
        For a range outside its domain, or a drawn lens that cannot see even the low end
        of ``vfov_range`` (only with ``parameter_ranges`` beyond the typical ones).

    Examples
    --------
    >>> import numpy as np, pfields as pf
    >>> cams = pf.sample_cameras(3, np.random.default_rng(0), preset="tartanair")
    >>> [round(c.vfov, 6) for c in cams] == [round(np.radians(74), 6)] * 3
    True
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 0 <= n <= MAX_CAMERAS:
        raise InvalidInputError(
            f"n must be a whole number in [0, {MAX_CAMERAS}] (pfields.limits.MAX_CAMERAS); "
            f"got {n!r}"
        )
    generator = check_rng("rng", rng)
    cls = model_class(model)
    if not issubclass(cls, IntrinsicCamera):
        raise InvalidInputError(
            f"model must be one of {samplable_models()} (models built from a field of view); "
            f"got {model!r}"
        )
    name = "training" if preset is None else preset
    if not isinstance(name, str) or name not in PRESETS:
        raise InvalidInputError(f"preset must be one of {tuple(PRESETS)}; got {preset!r}")
    base = PRESETS[name]
    w = check_size("width", width)
    h = check_size("height", height)
    half = math.pi / 2
    roll_range = base["roll_range"] if roll_range is None else roll_range
    pitch_range = base["pitch_range"] if pitch_range is None else pitch_range
    vfov_range = base["vfov_range"] if vfov_range is None else vfov_range
    roll = _check_range("roll_range", roll_range, -2 * math.pi, 2 * math.pi)
    pitch = _check_range("pitch_range", pitch_range, -half, half)
    vfov = _check_range("vfov_range", vfov_range, 0.0, math.pi, open_low=True)
    if vfov[1] >= math.pi:
        raise InvalidInputError(f"vfov_range must lie inside (0, π) radians; got {vfov}")
    pp = _check_range("principal_point_range", principal_point_range, -10.0, 10.0)
    if parameter_ranges is not None and not isinstance(parameter_ranges, Mapping):
        raise InvalidTypeError(
            "parameter_ranges must be a mapping of parameter names to (low, high) pairs; got "
            f"{type(parameter_ranges).__name__}"
        )
    ranges = dict(parameter_ranges or {})
    unknown = sorted(set(ranges) - {p.name for p in cls.parameters})
    if unknown:
        raise InvalidInputError(
            f"parameter_ranges names {unknown}, which a {model} camera does not have; its "
            f"parameters are {[p.name for p in cls.parameters]}"
        )
    own = {
        p.name: _check_range(
            f"parameter_ranges[{p.name!r}]", ranges.get(p.name, p.typical), p.low, p.high
        )
        for p in cls.parameters
    }
    count = int(n)
    rolls = generator.uniform(roll[0], roll[1], count)
    pitches = generator.uniform(pitch[0], pitch[1], count)
    vfovs = generator.uniform(vfov[0], vfov[1], count)
    dxs = generator.uniform(pp[0], pp[1], count)
    dys = generator.uniform(pp[0], pp[1], count)
    draws = {k: generator.uniform(lo, hi, count) for k, (lo, hi) in own.items()}
    out: list[Camera] = []
    for k in range(count):
        cx, cy = w / 2 + float(dxs[k]) * w, h / 2 + float(dys[k]) * h
        lens = {name: float(v[k]) for name, v in draws.items()}
        out.append(
            cls.sample(
                w,
                h,
                vfov=_within_lens(cls, model, lens, vfov, float(vfovs[k])),
                roll=float(rolls[k]),
                pitch=float(pitches[k]),
                cx=cx,
                cy=cy,
                **lens,
            )
        )
    return out


def _within_lens(
    cls: type[IntrinsicCamera],
    model: str,
    lens: dict[str, float],
    vfov_range: tuple[float, float],
    vfov: float,
) -> float:
    """The drawn ``vfov``, in ``vfov_range`` bounded by what the drawn lens can see.

    For a lens whose ``max_vfov`` (its fold) is not above ``vfov_range[1]``, with
    ``top = FOLD_MARGIN · max_vfov``: a draw below ``top`` is kept, a draw in
    ``[top, high]`` is mapped linearly onto ``[low, top]``. The result is uniform on
    ``[low, top]`` (the kept draws have density ``1/(high − low)`` there, the mapped ones
    add ``(high − top)/((high − low)(top − low))``: together ``1/(top − low)``), and every
    draw that lies below ``top`` is the camera it was before the bound.
    """
    low, high = vfov_range
    limit = cls.max_vfov(lens)
    if high < limit:  # every draw exists
        return vfov
    top = FOLD_MARGIN * limit
    if low >= top:
        given = ", ".join(f"{k}={x:.6g}" for k, x in lens.items())
        raise InvalidInputError(
            f"vfov_range starts at {low:.6g} radians, but a {model} camera with {given} "
            f"(drawn from parameter_ranges) sees at most {limit:.6g} radians (its fold); "
            "lower vfov_range or narrow parameter_ranges"
        )
    if vfov < top:
        return vfov
    return low + (vfov - top) * ((top - low) / (high - top))
