"""``pfields models [MODEL]``: the registered camera models (``pfields.cameras.describe``)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ._common import EXIT_STATUS, add_command

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields models                  # every model: parameters, what calibrate fits, other names
  pfields models brown_conrady    # one model: each parameter's domain and default
  pfields models --json | python -m json.tool
"""


def register(subparsers: Any) -> None:
    """Add the ``models`` sub-command."""
    from ..cameras import MODELS

    parser = add_command(
        subparsers,
        "models",
        help="list the camera models: parameters, domains, defaults, other tools' names",
        description=(
            "List every registered camera model with its own parameters, what "
            "'pfields calibrate' estimates by default, and the names COLMAP, OpenCV and "
            "GeoCalib give it (from the conversions in pfields.interop). With MODEL, every "
            "parameter of that model with its domain, default and unit."
        ),
        examples=EXAMPLES,
    )
    parser.add_argument(
        "model", nargs="?", choices=list(MODELS), metavar="MODEL", help="one model in detail"
    )
    parser.add_argument("--json", action="store_true", help="JSON (a list, or one object)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields models``."""
    from .. import interop  # noqa: F401  (registers the COLMAP, OpenCV and GeoCalib names)
    from ..cameras import describe, describe_all

    descriptions = [describe(args.model)] if args.model else describe_all()
    if args.json:
        data = [d.as_dict() for d in descriptions]
        print(json.dumps(data[0] if args.model else data, indent=2))
    elif args.model:
        _print_one(descriptions[0])
    else:
        _print_table(descriptions)
    return EXIT_STATUS["ok"]


def _names(d: Any) -> str:
    return "; ".join(f"{tool} {', '.join(names)}" for tool, names in d.names.items()) or "—"


def _print_table(descriptions: list[Any]) -> None:
    intrinsic = {"fx", "fy", "cx", "cy", "roll", "pitch"}
    print(f"{'model':27} {'own parameters (calibrate fits *)':40} other names")
    for d in descriptions:
        own = [p for p in d.parameters if p.name not in intrinsic]
        text = " ".join(p.name + ("*" if p.name in d.estimated else "") for p in own)
        if not d.parameters:
            text = "(a base camera and a homography; not fitted)"
        print(f"{d.model:27} {text or '—':40} {_names(d)}")
    print(
        "\nEvery model with focal lengths also has fx, fy, cx, cy (px) and roll, pitch (rad); "
        "calibrate fits roll, pitch, one focal, cx, cy and the starred parameters by default "
        "('pfields models MODEL' for domains and defaults)."
    )


def _print_one(d: Any) -> None:
    print(f"{d.model} (pfields.{d.class_name}): {d.summary.replace('``', '')}")
    if not d.parameters:
        print("  no parameters of its own: a base camera and a homography; not fitted")
    for p in d.parameters:
        default = "required" if p.default is None else f"default {p.default:g}"
        fitted = "fitted by default" if p.estimated else "held unless --estimate"
        if p.name in ("fx", "fy") and p.estimated:
            fitted += " (one focal; --separate-focals for two)"
        if p.name in ("cx", "cy") and not p.estimated:
            fitted = "never fitted (the field does not determine it)"
        unit = f"({p.unit})" if p.unit else ""
        print(
            f"  {p.name:6} {unit:5} {p.domain}, {default}" + (f", {fitted}" if d.estimated else "")
        )
    if d.special_cases:
        print(f"  contains: {', '.join(d.special_cases)}")
    print(f"  other names: {_names(d)}")
