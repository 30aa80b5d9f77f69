"""``pfields evaluate PRED GT``: the paper's error table (the engine is ``pfields.evaluation``).

Exit status 0, 1 when some files failed (each reported by name on stderr, the others
evaluated), 2 for bad arguments or unreadable folders, 130/143 when interrupted (Ctrl-C /
SIGTERM).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ..evaluation import THREADS, Row, csv_header, csv_row, evaluate_paths, json_row
from ._common import EXIT_STATUS, add_command
from ._jobs import add_executor_arguments, executor_from, run_job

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
            "  pfields evaluate predictions/ ground_truth/ --workers 0 --jsonl > rows.jsonl\n"
        ),
        help="error table of predicted vs ground-truth field files",
        description=(
            "Compare predicted Perspective Field files with ground-truth ones and print the "
            "paper's table: Up and Latitude mean, median and percentage of pixels below "
            "--threshold-deg. PRED and GT are two folders of .npz field files (matched by "
            "name) or two files. Bad or unmatched files are reported by name and skipped; "
            "the exit status is then 1. --csv and --jsonl write each row as soon as its "
            "pair is done."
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
    out.add_argument(
        "--jsonl",
        action="store_true",
        help="print JSON lines: one object per image (or failure), then {'summary': ...}",
    )
    add_executor_arguments(parser)
    parser.add_argument(
        "--threads",
        type=int,
        default=THREADS,
        metavar="N",
        help=f"pairs evaluated at once by threads of this process when no worker process "
        f"is started (default {THREADS}: one reads the next pair while the other computes; "
        "1: one at a time); the output is the same",
    )
    shown = parser.add_mutually_exclusive_group()
    shown.add_argument(
        "--progress", action="store_true", help="progress bar on stderr (default: on a terminal)"
    )
    shown.add_argument("--quiet", action="store_true", help="no progress bar")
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
    if not 1 <= args.threads <= 64:
        print(
            f"pfields evaluate: --threads must lie in [1, 64]; got {args.threads}", file=sys.stderr
        )
        return 2
    progress = args.progress or (not args.quiet and sys.stderr.isatty())

    def on_row(row: Row) -> None:
        if row.failure is not None:
            print(f"pfields evaluate: {row.name}: {row.failure}", file=sys.stderr)
        if args.jsonl:
            print(json_row(row), flush=True)
        elif args.csv and row.errors is not None:
            print(csv_row(row.name, row.errors), flush=True)

    def job() -> int:
        if args.csv:
            print(csv_header(), flush=True)
        with executor_from(args) as executor:
            result = evaluate_paths(
                args.pred,
                args.gt,
                mask_dir=args.mask_dir,
                threshold_deg=threshold,
                protocol=args.protocol,
                executor=executor,
                workers=args.workers,
                threads=args.threads,
                progress=progress,
                on_row=on_row,
            )
        s = result.summary
        if args.json:
            print(result.to_json(threshold, args.protocol))
        elif args.jsonl:
            print(json.dumps({"summary": None if s is None else s.as_dict()}))
        elif args.csv:
            if s is not None:
                print(csv_row(f"<{s.protocol}>", s))
        elif s is not None:
            print(result.table(threshold))
        if s is None:
            print("pfields evaluate: no image could be evaluated", file=sys.stderr)
        failed = result.failures or s is None
        return EXIT_STATUS["some failed"] if failed else EXIT_STATUS["ok"]

    return run_job("evaluate", job)
