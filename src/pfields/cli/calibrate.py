"""``pfields calibrate FIELD.npz``: camera parameters from a saved Perspective Field."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..calibration import DEFAULT_LOSS, calibratable_models
from ..cameras import Pinhole

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``calibrate`` sub-command to the ``pfields`` parser."""
    parser = subparsers.add_parser(
        "calibrate",
        help="estimate camera parameters from a field file",
        description=(
            "Fit a camera (roll, pitch, field of view, principal point; xi for the unified "
            "model) to a Perspective Field saved with pfields.save_field. Prints degrees "
            "and pixels with standard errors; exit status 1 if the fit did not succeed."
        ),
    )
    parser.add_argument("field", metavar="FIELD.npz", help="field file (pfields.save_field)")
    parser.add_argument(
        "--model",
        choices=calibratable_models(),
        default=Pinhole.model,
        help=f"camera model to fit (default: {Pinhole.model})",
    )
    parser.add_argument(
        "--fixed-principal-point",
        action="store_true",
        help="hold the principal point at the image centre (the centred variant)",
    )
    parser.add_argument(
        "--separate-focals", action="store_true", help="estimate fx and fy separately"
    )
    parser.add_argument(
        "--loss",
        choices=("huber", "linear", "soft_l1", "cauchy", "arctan"),
        default=DEFAULT_LOSS,
        help=f"robust loss (default: {DEFAULT_LOSS})",
    )
    parser.add_argument(
        "--max-pixels",
        type=int,
        default=None,
        help="number of pixels on the residual grid (default 4096; 0 = every pixel)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields calibrate``; returns the exit status."""
    from ..calibration import DEFAULT_MAX_PIXELS, calibrate
    from ..calibration.report import report as make_report
    from ..errors import PFieldsError
    from ..io import load_field

    try:
        field = load_field(args.field)
        max_pixels = args.max_pixels
        if max_pixels is None:
            max_pixels = DEFAULT_MAX_PIXELS
        elif max_pixels == 0:
            max_pixels = None
        result = calibrate(
            field,
            args.model,
            estimate_principal_point=not args.fixed_principal_point,
            separate_focals=args.separate_focals,
            loss=args.loss,
            max_pixels=max_pixels,
        )
    except (PFieldsError, OSError) as error:
        print(f"pfields calibrate: error: {error}", file=sys.stderr)
        return 2
    report = make_report(result)
    if args.json:
        print(json.dumps(report, indent=2, allow_nan=True))
    else:
        status = "ok" if result.success else "FAILED"
        print(f"{args.field}: {report['model'] or args.model} fit {status} — {result.message}")
        fixed = set(report["fixed"])
        for name, value in report["values"].items():
            spread = report["stderr"][name]
            note = "  (fixed)" if name in fixed else f" ± {spread:.3g}"
            print(f"  {name:9} {value:12.6f}{note}")
        print(
            f"  {result.pixel_count} pixels, {result.iterations} iterations, "
            f"{1000 * result.elapsed:.1f} ms"
        )
    return 0 if result.success else 1
