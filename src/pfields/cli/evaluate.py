"""``pfields evaluate PRED GT``: the paper's error table (the engine is ``pfields.evaluation``).

Exit status 0, 1 when some files failed (each reported by name on stderr), 2 for bad
arguments.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ..errors import PFieldsError
from ..evaluation import evaluate_paths
from ._common import add_command

__all__ = ["register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``evaluate`` sub-command."""
    parser = add_command(
        subparsers,
        "evaluate",
        examples=(
            "  pfields evaluate predictions/ ground_truth/\n"
            "  pfields evaluate pred.npz gt.npz --json\n"
            "  pfields evaluate predictions/ ground_truth/ --mask-dir masks/ --csv > errors.csv\n"
        ),
        help="error table of predicted vs ground-truth field files",
        description=(
            "Compare predicted Perspective Field files with ground-truth ones and print the "
            "paper's table: Up and Latitude mean, median and percentage of pixels below "
            "--threshold-deg. PRED and GT are two folders of .npz field files (matched by "
            "name) or two files. Bad or unmatched files are reported by name and skipped; "
            "the exit status is then 1."
        ),
    )
    parser.add_argument("pred", type=Path, help="folder of predicted .npz fields, or one file")
    parser.add_argument("gt", type=Path, help="folder of ground-truth .npz fields, or one file")
    parser.add_argument(
        "--mask-dir",
        type=Path,
        default=None,
        help="folder of masks named like the fields (NAME.npy bool/0-1 array, or NAME.png "
        "with non-zero inside); only masked pixels are evaluated",
    )
    parser.add_argument(
        "--threshold-deg",
        type=float,
        default=5.0,
        help="threshold of the 'within' fractions, degrees (default 5)",
    )
    parser.add_argument(
        "--protocol",
        choices=("paper", "pooled", "evaluator"),
        default="paper",
        help="how images are combined (see pfields.aggregate; default paper)",
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print JSON instead of the table")
    out.add_argument("--csv", action="store_true", help="print CSV (one row per image + total)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields evaluate``; returns 0, 1 (some files failed) or 2 (bad arguments)."""
    threshold = args.threshold_deg
    if not (math.isfinite(threshold) and 0 < threshold <= 180):
        print(
            f"pfields evaluate: --threshold-deg must lie in (0, 180]; got {threshold}",
            file=sys.stderr,
        )
        return 2
    try:
        result = evaluate_paths(
            args.pred,
            args.gt,
            mask_dir=args.mask_dir,
            threshold_deg=threshold,
            protocol=args.protocol,
        )
    except PFieldsError as error:
        print(f"pfields evaluate: {error}", file=sys.stderr)
        return 2
    for name, message in result.failures.items():
        print(f"pfields evaluate: {name}: {message}", file=sys.stderr)
    if args.json:
        print(result.to_json(threshold, args.protocol))
    elif args.csv:
        print(result.to_csv())
    elif result.summary is not None:
        print(result.table(threshold))
    else:
        print("pfields evaluate: no image could be evaluated", file=sys.stderr)
    return 1 if result.failures or result.summary is None else 0
