"""The shared base of the models with focal lengths and a principal point.

[`IntrinsicCamera`][pfields.cameras._intrinsic.IntrinsicCamera] validates
``width, height, fx, fy, cx, cy, roll, pitch`` and the
model's own [`Parameter`][pfields.cameras._intrinsic.Parameter] values once, and implements what
every such model shares:
crops and resizes (a principal-point shift and a scaling), flips and quarter turns for the
models that declare the symmetry, the constructors from a field of view, and the
declarations calibration and the samplers read.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

from .._checks import check_finite, check_image_size, check_size
from ..errors import InvalidInputError, InvalidTypeError
from ..limits import EXTENT_LIMIT, FOCAL_LIMIT, MAX_PIXELS, MAX_SIZE, PARAMETER_LIMIT
from ._base import Camera, override, replace_fields, set_fields
from ._batch import Host, array_parameters, check_each, first_bad, indexed, positive_up_to, within
from .rotation import ROLL_LIMIT, check_pitch, check_roll, wrap_angle

__all__ = ["IntrinsicCamera", "Parameter"]

C = TypeVar("C", bound="IntrinsicCamera")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A model's own parameter beyond ``fx, fy, cx, cy``, roll and pitch.

    Attributes
    ----------
    name : str
        The dataclass field of the model (e.g. ``"xi"``).
    low, high : float
        Closed domain of valid values (``±inf`` for none); checked on construction. Values
        are also limited to ``|v| ≤ PARAMETER_LIMIT`` (``1e6``,
        [`pfields.limits`][pfields.limits]) where the declared domain is wider.
    default : float
        Value when not given (e.g. by
        [`IntrinsicCamera.from_fov`][pfields.cameras._intrinsic.IntrinsicCamera.from_fov]) and when
        calibration
        does not estimate the parameter.
    typical : (float, float)
        Range that the camera samplers ([`pfields.sample_cameras`][pfields.sample_cameras]) and the
        test
        strategies ([`pfields.testing.cameras`][pfields.testing.cameras]) draw from.
    starts : tuple of float
        Values calibration starts from when it estimates the parameter (default:
        ``(default,)``).
    estimated : bool
        Whether [`pfields.calibrate`][pfields.calibrate] estimates it unless told otherwise.
    prior : float or None
        The spread of real lenses' values: when calibration estimates the parameter it adds
        a Gaussian prior ``(default, prior)`` (unless the call's ``priors`` name it), for
        terms a field alone does not separate from the others (the prism terms from the
        tangential ones and the principal point). None: no prior.
    """

    name: str
    low: float = -math.inf
    high: float = math.inf
    default: float = 0.0
    typical: tuple[float, float] = (0.0, 0.0)
    starts: tuple[float, ...] = ()
    estimated: bool = True
    prior: float | None = None

    @functools.cached_property
    def domain(self) -> tuple[float, float]:
        """The enforced closed range: ``[low, high]`` within ``±PARAMETER_LIMIT`` (kept)."""
        return max(self.low, -PARAMETER_LIMIT), min(self.high, PARAMETER_LIMIT)

    def check(self, value: Any, name: str | None = None) -> float:
        """``value`` as a float inside the domain, or an error naming the parameter.

        ``name`` (default the parameter's) is the name the message gives, e.g. ``k1[3]``
        for an element of a batch.
        """
        label = self.name if name is None else name
        v = check_finite(label, value)
        low, high = self.domain
        if not low <= v <= high:
            raise InvalidInputError(f"{label} must lie in [{low:g}, {high:g}]; got {v:g}")
        return v

    def check_as(self, name: str, value: Any) -> float:
        """``check(value, name)``: the argument order of the batch checks."""
        return self.check(value, name)

    @property
    def start_values(self) -> tuple[float, ...]:
        """Calibration's starting values (``starts`` or the default)."""
        return self.starts or (self.default,)


def _check_focal(name: str, value: Any) -> float:
    f = check_finite(name, value)
    if not 0 < f <= FOCAL_LIMIT:
        raise InvalidInputError(
            f"{name} must lie in (0, {FOCAL_LIMIT:g}] pixels (pfields.limits.FOCAL_LIMIT); "
            f"got {f:g}"
        )
    return f


def _check_principal(
    name: str, value: Any, focal: float, size: int, side: str, f_name: str | None = None
) -> float:
    """The principal point, within ``EXTENT_LIMIT`` focal lengths of both image edges.

    ``f_name`` names the focal in messages (default ``fx`` for ``cx``, ``fy`` for ``cy``).
    """
    c = check_finite(name, value)
    reach = EXTENT_LIMIT * focal
    f_name = f_name or "f" + name[1]
    if size > 2 * reach:
        raise InvalidInputError(
            f"{f_name} = {focal:g} is too short for an image {size} pixels {side}: the image "
            f"would span more than {2 * EXTENT_LIMIT:g} focal lengths "
            f"(pfields.limits.EXTENT_LIMIT); {f_name} must be ≥ {size / (2 * EXTENT_LIMIT):.6g}"
        )
    if not size - reach <= c <= reach:
        raise InvalidInputError(
            f"{name} must lie within {EXTENT_LIMIT:g} focal lengths of the image edges, in "
            f"[{size - reach:.6g}, {reach:.6g}] pixels for {f_name} = {focal:g} "
            f"(pfields.limits.EXTENT_LIMIT); got {c:g}"
        )
    return c


def _check_principal_each(name: str, raw: Any, focal: Any, host: Host, size: int, side: str) -> Any:
    """``_check_principal`` for numbers or arrays (each element against its own focal)."""
    f_name = "f" + name[1]
    c_host, f_host = host.get(name), host.get(f_name)
    if c_host is None and f_host is None:
        return _check_principal(name, raw, focal, size, side)
    c = np.asarray(c_host if c_host is not None else check_finite(name, raw), dtype=np.float64)
    f = np.asarray(f_host if f_host is not None else focal, dtype=np.float64)
    c, f = np.broadcast_arrays(c, f)
    reach = EXTENT_LIMIT * f
    with np.errstate(invalid="ignore"):
        good = np.isfinite(c) & (size <= 2 * reach) & (size - reach <= c) & (c <= reach)
    where = first_bad(good)
    if where is None:
        return raw
    label = indexed(name, where) if c_host is not None else name
    f_label = indexed(f_name, where) if f_host is not None else f_name
    _check_principal(label, float(c[where]), float(f[where]), size, side, f_label)
    raise InvalidInputError(f"{label} is outside its domain; got {float(c[where]):g}")


@functools.cache
def _float_domains(model: type[IntrinsicCamera]) -> tuple[tuple[str, float, float], ...]:
    """``(name, low, high)`` of the values a model checks against a closed range.

    The own parameters' domains, roll's and pitch's: the ranges ``__post_init__`` checks
    them against (``Parameter.domain``, ``check_roll``, ``check_pitch``), kept per model.
    """
    own = tuple((p.name, *p.domain) for p in model.parameters)
    return (*own, ("roll", -ROLL_LIMIT, ROLL_LIMIT), ("pitch", -math.pi / 2, math.pi / 2))


def _passes_as_floats(camera: IntrinsicCamera) -> bool:
    """Whether ``camera``'s values pass every check of ``__post_init__`` unchanged.

    The checks' fast path for the common camera (one built from numbers the library
    computed, a calibration's trial, a crop): the sizes ints in ``[1, MAX_SIZE]`` with
    ``width · height ≤ MAX_PIXELS``, every other value a Python float inside its domain
    (the checks' own bounds; NaN and ±inf fail every comparison), the principal point
    within ``EXTENT_LIMIT`` focal lengths of the image edges. The checks would store each
    value as it is. False: the checks decide (they raise, or convert what is not a float).
    """
    w, h = camera.width, camera.height
    if type(w) is not int or type(h) is not int:
        return False
    if not (1 <= w <= MAX_SIZE and 1 <= h <= MAX_SIZE and w * h <= MAX_PIXELS):
        return False
    for name, low, high in _float_domains(type(camera)):
        value = getattr(camera, name)
        if type(value) is not float or not low <= value <= high:
            return False
    for c, f, size in ((camera.cx, camera.fx, w), (camera.cy, camera.fy, h)):
        if type(f) is not float or type(c) is not float or not 0.0 < f <= FOCAL_LIMIT:
            return False
        reach = EXTENT_LIMIT * f
        if not (size <= 2 * reach and size - reach <= c <= reach):
            return False
    return True


@dataclasses.dataclass(frozen=True)
class IntrinsicCamera(Camera):
    """Base of the models ``pixel = (fx·mx(s) + cx, fy·my(s) + cy)``.

    ``m(s)`` is the model's normalised image of the ray ``s`` (a function of the model's
    own ``parameters``). Subclasses declare their dataclass fields in the order
    ``width, height, fx, fy, cx, cy``, their own parameters, then ``roll`` and ``pitch``
    (default 0), and implement the kernels of [`Camera`][pfields.cameras._intrinsic.Camera].

    Parameters
    ----------
    width, height : int
        Image size in pixels, each in ``[1, MAX_SIZE]`` with ``width · height ≤ MAX_PIXELS``
        ([`pfields.limits`][pfields.limits]).
    fx, fy : float
        Focal lengths in pixels, in ``(0, FOCAL_LIMIT]`` (``1e12``).
    cx, cy : float
        Principal point in pixels (pixel centres at ``+0.5``; centred is ``(W/2, H/2)``),
        within ``EXTENT_LIMIT`` (``1e6``) focal lengths of every image edge:
        ``cx ∈ [W − 1e6·fx, 1e6·fx]``, ``cy ∈ [H − 1e6·fy, 1e6·fy]``. So a focal must be at
        least ``W / 2e6`` (``H / 2e6``). docs/reliability.md derives these limits: inside
        them float64 fields are exact to rounding and float32 fields agree with them to
        2e-5 rad.

    Raises
    ------
    InvalidInputError
        For a value outside its domain, the domain stated in the message.
    InvalidTypeError
        For a value that is not a real number (``True`` is not a size).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if _passes_as_floats(self):  # every value a float in its domain: nothing to clean
            set_fields(self, _batch_shape=(), _arrays=False)
            return
        width, height = check_image_size(self.width, self.height)
        raw = {name: getattr(self, name) for name in self._batch_fields()}
        batch_shape, host = array_parameters(self.model, raw)
        values: dict[str, Any] = {"width": width, "height": height}
        for axis, size, side in (("x", width, "wide"), ("y", height, "high")):
            f_name, c_name = f"f{axis}", f"c{axis}"
            f = check_each(
                f_name, raw[f_name], host.get(f_name), _check_focal, positive_up_to(FOCAL_LIMIT)
            )
            values[f_name] = f
            values[c_name] = _check_principal_each(c_name, raw[c_name], f, host, size, side)
        for p in self.parameters:
            values[p.name] = check_each(
                p.name, raw[p.name], host.get(p.name), p.check_as, within(*p.domain)
            )
        values["roll"] = check_each(
            "roll", raw["roll"], host.get("roll"), check_roll, within(-ROLL_LIMIT, ROLL_LIMIT)
        )
        values["pitch"] = check_each(
            "pitch",
            raw["pitch"],
            host.get("pitch"),
            check_pitch,
            within(-math.pi / 2, math.pi / 2),
        )
        set_fields(self, **values, _batch_shape=batch_shape, _arrays=bool(host))

    # -- constructors ------------------------------------------------------------------------

    @classmethod
    def parameter_values(cls, parameters: Mapping[str, Any] | None = None) -> dict[str, float]:
        """The model's own parameters from ``parameters``, defaults filled in, validated.

        ``None`` (only ``None``: an empty array is not "no parameters") means the defaults.

        Raises
        ------
        InvalidInputError
            For a name the model does not have or a value outside its domain.
        """
        if parameters is None:
            parameters = {}
        if not isinstance(parameters, Mapping) or not all(isinstance(k, str) for k in parameters):
            raise InvalidTypeError(
                f"parameters must be a mapping of parameter names to values; "
                f"got {type(parameters).__name__}"
            )
        known = {p.name: p for p in cls.parameters}
        unknown = sorted(set(parameters) - set(known))
        if unknown:
            raise InvalidInputError(
                f"a {cls.model} camera has no parameter {', '.join(unknown)}; its own "
                f"parameters are {sorted(known) or 'none'}"
            )
        return {n: p.check(parameters.get(n, p.default)) for n, p in known.items()}

    @classmethod
    def max_vfov(cls, parameters: Mapping[str, Any] | None = None) -> float:
        """Largest centred vertical field of view (radians) the model reaches.

        With these own parameters (defaults for those not given): twice the largest angle
        off the optical axis that the model projects.
        """
        return 2 * math.pi

    @classmethod
    def _unit(cls: type[C], **parameters: Any) -> C:
        """The camera of unit focal lengths with its principal point at the origin.

        Its pixels are the model's normalised image coordinates (a 2×2 image, which no
        caller looks at); the model's own parameters as given.
        """
        return cls(width=2, height=2, fx=1.0, fy=1.0, cx=0.0, cy=0.0, **parameters)

    @classmethod
    def _unit_radius(cls, angle: float, parameters: Mapping[str, Any]) -> float:
        """How far from the principal point (unit focal) the ray ``angle`` off the axis lands.

        NaN where the model does not project that ray (or not to a positive radius).
        """
        unit = cls._unit(**parameters)
        with np.errstate(all="ignore"):
            _, y, valid = unit._project_c(
                np.array([0.0]), np.array([math.sin(angle)]), np.array([math.cos(angle)])
            )
        rho = float(y[0])
        return rho if bool(valid[0]) and math.isfinite(rho) and rho > 0 else math.nan

    @classmethod
    def _focal_for_vfov(cls, height: int, vfov: float, parameters: dict[str, float]) -> float:
        """Square-pixel focal whose centred vertical field of view is ``vfov``.

        Generic route: the ray ``vfov / 2`` off the axis, projected with a unit focal,
        lands ``ρ`` from the principal point; the focal is ``(H/2) / ρ``.
        """
        rho = cls._unit_radius(vfov / 2.0, parameters)
        if math.isnan(rho):
            raise InvalidInputError(
                f"vfov = {vfov:g} radians is wider than a {cls.model} camera with "
                f"{parameters or 'these parameters'} can see"
            )
        return (height / 2.0) / rho

    @classmethod
    def from_fov(
        cls: type[C],
        width: int,
        height: int,
        vfov: float,
        *,
        roll: float = 0.0,
        pitch: float = 0.0,
        cx: float | None = None,
        cy: float | None = None,
        **parameters: float,
    ) -> C:
        """Square-pixel camera whose centred vertical field of view is ``vfov``.

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        vfov : float
            Twice the angle in radians between the optical axis and the rays through
            ``(cx, cy ± H/2)``, in ``(0, max_vfov)``
            ([`max_vfov`][pfields.cameras._intrinsic.IntrinsicCamera.max_vfov]; π for the
            pinhole). The pinhole's ``fy = H / (2 tan(vfov/2))``.
        roll, pitch : float, optional
            Radians.
        cx, cy : float, optional
            Principal point in pixels; default the image centre ``(W/2, H/2)``.
        **parameters : float
            The model's own parameters (e.g. ``xi`` of the unified model); defaults for
            those not given.

        Returns
        -------
        IntrinsicCamera
            A camera of this model.
        """
        h = check_size("height", height)
        w = check_size("width", width)
        v = check_finite("vfov", vfov)
        values = cls.parameter_values(parameters)
        limit = cls.max_vfov(values)
        if not 0.0 < v < limit:
            hint = ""
            if math.pi < v < math.degrees(limit):  # no radians: degrees, most likely
                hint = f"; did you mean {cls.__name__}.from_degrees(vfov_deg={v:g})?"
            pi = "π" if limit == math.pi else f"{limit:.6g}"
            lens = ", ".join(f"{k}={x:g}" for k, x in values.items())
            which = f"a {cls.model} camera with {lens}" if lens else f"a {cls.model} camera"
            raise InvalidInputError(
                f"vfov must lie in (0, {pi}) radians for {which}; got {v:g}{hint}"
            )
        try:
            f = cls._focal_for_vfov(h, v, values)
        except (ZeroDivisionError, OverflowError):  # vfov so narrow that tan(vfov/2) is 0
            f = math.inf
        if not f <= FOCAL_LIMIT:
            raise InvalidInputError(
                f"vfov = {v:g} radians is too narrow for a height of {h} px: its focal length "
                f"exceeds {FOCAL_LIMIT:g} px (pfields.limits.FOCAL_LIMIT)"
            )
        model: Any = cls  # subclasses declare roll and pitch
        out: C = model(
            w,
            h,
            f,
            f,
            w / 2.0 if cx is None else cx,
            h / 2.0 if cy is None else cy,
            **values,
            roll=roll,
            pitch=pitch,
        )
        return out

    @classmethod
    def from_degrees(
        cls: type[C],
        width: int,
        height: int,
        *,
        vfov_deg: float,
        roll_deg: float = 0.0,
        pitch_deg: float = 0.0,
        cx: float | None = None,
        cy: float | None = None,
        **parameters: float,
    ) -> C:
        """Square-pixel camera from angles in degrees (for people; the API is in radians).

        Parameters
        ----------
        width, height : int
            Image size in pixels.
        vfov_deg : float
            Centred vertical field of view in degrees, in ``(0, degrees(max_vfov))``
            (``(0, 180)`` for the pinhole).
        roll_deg, pitch_deg : float, optional
            Degrees: roll in ``[-360, 360]``, pitch in ``[-90, 90]`` (> 0 looks up).
        cx, cy : float, optional
            Principal point in pixels; default the image centre.
        **parameters : float
            The model's own parameters.

        Raises
        ------
        InvalidInputError
            For an angle outside its range, named by its argument and in degrees.
        """
        values = cls.parameter_values(parameters)
        top = math.degrees(cls.max_vfov(values))
        v = check_finite("vfov_deg", vfov_deg)
        if not 0.0 < v < top:
            raise InvalidInputError(f"vfov_deg must lie in (0, {top:g}) degrees; got {v:g}")
        r = check_finite("roll_deg", roll_deg)
        roll_top = math.degrees(ROLL_LIMIT)
        if not -roll_top <= r <= roll_top:
            raise InvalidInputError(
                f"roll_deg must lie in [{-roll_top:g}, {roll_top:g}] degrees; got {r:g}"
            )
        p = check_finite("pitch_deg", pitch_deg)
        if not -90.0 <= p <= 90.0:
            raise InvalidInputError(f"pitch_deg must lie in [-90, 90] degrees; got {p:g}")
        return cls.from_fov(
            width,
            height,
            math.radians(v),
            roll=math.radians(r),
            pitch=math.radians(p),
            cx=cx,
            cy=cy,
            **values,
        )

    @classmethod
    def sample(
        cls: type[C],
        width: int,
        height: int,
        *,
        vfov: float,
        roll: float,
        pitch: float,
        cx: float,
        cy: float,
        **parameters: float,
    ) -> C:
        """A camera for the samplers and test strategies: ``from_fov`` by default.

        Models narrow it where a field of view alone leaves them outside their useful
        domain (an equirectangular view keeps at most 360° of longitude).
        """
        return cls.from_fov(width, height, vfov, roll=roll, pitch=pitch, cx=cx, cy=cy, **parameters)

    # -- transform hooks -----------------------------------------------------------------------

    def replace(self: C, **changes: Any) -> C:
        """Return a copy with some parameters changed (validated again)."""
        out: C = replace_fields(self, changes)
        return out

    @override
    def _crop(self, x0: int, y0: int, width: int, height: int) -> IntrinsicCamera:
        return self.replace(width=width, height=height, cx=self.cx - x0, cy=self.cy - y0)

    @override
    def _resize(self, width: int, height: int) -> IntrinsicCamera:
        sx, sy = width / self.width, height / self.height
        return self.replace(
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=self.cx * sx,
            cy=self.cy * sy,
        )

    @override
    def _hflip(self) -> IntrinsicCamera | None:
        if not self.mirror_symmetric:
            return None
        return self.replace(cx=self.width - self.cx, roll=wrap_angle(-self.roll))

    @override
    def _vflip(self) -> IntrinsicCamera | None:
        if not self.mirror_symmetric:
            return None
        return self.replace(cy=self.height - self.cy, roll=wrap_angle(math.pi - self.roll))

    @override
    def _rot90(self) -> IntrinsicCamera | None:
        if not self.quarter_turn_symmetric:
            return None
        return self.replace(
            width=self.height,
            height=self.width,
            fx=self.fy,
            fy=self.fx,
            cx=self.cy,
            cy=self.width - self.cx,
            roll=wrap_angle(self.roll + math.pi / 2),
        )
