"""What each registered model is: its parameters, domains, defaults and other tools' names.

[`describe`][pfields.cameras.description.describe] reads everything from the model's own
declarations — its dataclass fields, its [`Parameter`][pfields.cameras.Parameter]
declarations (domain, default, whether calibration estimates it), its
``gauge_parameters`` and ``special_cases`` — and the names other tools give it from the
conversions that make it: each [`pfields.interop`][pfields.interop] module registers the
names of the models it converts with
[`register_names`][pfields.cameras.description.register_names] (``import pfields.interop``
does it; ``pfields models`` prints it all).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InvalidTypeError
from ..limits import EXTENT_LIMIT, FOCAL_LIMIT
from ._intrinsic import IntrinsicCamera
from ._registry import MODELS, model_class
from .rotation import ROLL_LIMIT

__all__ = [
    "ModelDescription",
    "ParameterDescription",
    "describe",
    "describe_all",
    "register_names",
]

#: The other tools' names of each model: tool → model → names, filled by pfields.interop.
_NAMES: dict[str, dict[str, tuple[str, ...]]] = {}


@dataclasses.dataclass(frozen=True)
class ParameterDescription:
    """One parameter of a model.

    Attributes
    ----------
    name : str
        The dataclass field (``"fx"``, ``"xi"``, ``"k1"``, ...).
    unit : str
        ``"px"``, ``"rad"`` or ``""`` (a coefficient of normalised coordinates).
    low, high : float
        The bounds checked on construction (``±inf``: none; a focal length is ``> 0``, a
        principal point is bounded by the image and the focal, see
        [`IntrinsicCamera`][pfields.IntrinsicCamera]).
    domain : str
        The domain for people (``"[-1e+06, 1e+06]"``, ``"(0, 1e+12]"``, ...).
    default : float or None
        Value when not given (None: it must be given).
    estimated : bool
        Whether [`pfields.calibrate`][pfields.calibrate] estimates it by default (``fx``
        and ``fy``: as one focal length).
    """

    name: str
    unit: str
    low: float
    high: float
    domain: str
    default: float | None
    estimated: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: infinite bounds as ``None``."""
        out = dataclasses.asdict(self)
        for key in ("low", "high"):
            out[key] = None if math.isinf(out[key]) else out[key]
        return out


@dataclasses.dataclass(frozen=True)
class ModelDescription:
    """A registered camera model as [`describe`][pfields.cameras.description.describe] tells it.

    Attributes
    ----------
    model : str
        The registry's name (``MODELS`` key, the ``model`` of camera files).
    class_name : str
        The class (``pfields.<class_name>``).
    summary : str
        The first line of the class's docstring.
    parameters : tuple of ParameterDescription
        For a model with focal lengths and a principal point: ``fx, fy, cx, cy``, the
        model's own parameters in declared order, then ``roll``, ``pitch``. Empty for a
        model made of another camera ([`Warped`][pfields.Warped]: a base camera and a
        homography).
    estimated : tuple of str
        What [`pfields.calibrate`][pfields.calibrate] fits by default: ``roll``,
        ``pitch``, ``focal`` (one focal, square pixels), ``cx``, ``cy`` (less the model's
        ``gauge_parameters``) and the own parameters declared as estimated. Empty for a
        model calibration does not fit.
    special_cases : tuple of str
        Models this one contains (e.g. ``"pinhole"`` with every coefficient 0).
    names : Mapping[str, tuple of str]
        Other tools' names of the model (``"COLMAP"``, ``"OpenCV"``, ``"GeoCalib"``), as
        the [`pfields.interop`][pfields.interop] conversions registered them.
    """

    model: str
    class_name: str
    summary: str
    parameters: tuple[ParameterDescription, ...]
    estimated: tuple[str, ...]
    special_cases: tuple[str, ...]
    names: Mapping[str, tuple[str, ...]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (``pfields models --json`` prints a list of these)."""
        return {
            "model": self.model,
            "class": self.class_name,
            "summary": self.summary,
            "parameters": [p.as_dict() for p in self.parameters],
            "estimated": list(self.estimated),
            "special_cases": list(self.special_cases),
            "names": {tool: list(names) for tool, names in self.names.items()},
        }


def register_names(tool: str, names: Mapping[str, Sequence[str]]) -> None:
    """Record the names ``tool`` gives registered models (called by pfields.interop).

    Parameters
    ----------
    tool : str
        The tool (``"COLMAP"``, ...). Registering it again replaces its names.
    names : Mapping[str, sequence of str]
        pfields model name → the tool's names of it.

    Raises
    ------
    InvalidInputError
        For a model that is not registered.
    InvalidTypeError
        For a tool or a name that is not a string.

    Notes
    -----
    The names stay while the tool's models are registered; a model registered later has
    none until the tool registers it.
    """
    if not isinstance(tool, str) or not tool:
        raise InvalidTypeError(f"tool must be a non-empty str; got {tool!r}")
    table: dict[str, tuple[str, ...]] = {}
    for model, given in names.items():
        model_class(model)  # a registered model, or an error naming the registered ones
        if isinstance(given, str) or not all(isinstance(n, str) for n in given):
            raise InvalidTypeError(f"names of {model}: a sequence of str; got {given!r}")
        table[model] = tuple(given)
    _NAMES[tool] = table


def describe(model: str) -> ModelDescription:
    """Describe a registered camera model.

    Parameters
    ----------
    model : str
        A name in ``pfields.cameras.MODELS`` (``"pinhole"``, ``"brown_conrady"``,
        ...).

    Returns
    -------
    ModelDescription

    Raises
    ------
    InvalidInputError
        For a name that is not registered (the message lists the registered ones).

    Examples
    --------
    >>> from pfields.cameras import describe
    >>> d = describe("unified")
    >>> [p.name for p in d.parameters]
    ['fx', 'fy', 'cx', 'cy', 'xi', 'roll', 'pitch']
    >>> d.estimated
    ('roll', 'pitch', 'focal', 'cx', 'cy', 'xi')
    """
    cls: Any = model_class(model)
    name = cls.model
    doc = inspect.getdoc(cls) or ""
    summary = doc.splitlines()[0] if doc else ""
    parameters: list[ParameterDescription] = []
    estimated: list[str] = []
    if isinstance(cls, type) and issubclass(cls, IntrinsicCamera):
        fitted = ("roll", "pitch", "focal", "cx", "cy")
        estimated = [n for n in fitted if n not in cls.gauge_parameters]
        estimated += [p.name for p in cls.parameters if p.estimated]
        focal = "focal" in estimated
        parameters += [
            ParameterDescription(f, "px", 0.0, FOCAL_LIMIT, f"(0, {FOCAL_LIMIT:g}]", None, focal)
            for f in ("fx", "fy")
        ]
        centre = f"within {EXTENT_LIMIT:g} focal lengths of the image edges"
        parameters += [
            ParameterDescription(c, "px", -math.inf, math.inf, centre, None, c in estimated)
            for c in ("cx", "cy")
        ]
        parameters += [
            ParameterDescription(
                p.name, "", *p.domain, f"[{p.domain[0]:g}, {p.domain[1]:g}]", p.default, p.estimated
            )
            for p in cls.parameters
        ]
        parameters += [
            ParameterDescription("roll", "rad", -ROLL_LIMIT, ROLL_LIMIT, "[-2π, 2π]", 0.0, True),
            ParameterDescription(
                "pitch", "rad", -math.pi / 2, math.pi / 2, "[-π/2, π/2]", 0.0, True
            ),
        ]
    return ModelDescription(
        model=name,
        class_name=cls.__name__,
        summary=summary,
        parameters=tuple(parameters),
        estimated=tuple(estimated),
        special_cases=tuple(cls.special_cases),
        names={tool: table[name] for tool, table in _NAMES.items() if table.get(name)},
    )


def describe_all() -> list[ModelDescription]:
    """[`describe`][pfields.cameras.description.describe] of every registered model, in order."""
    return [describe(name) for name in MODELS]
