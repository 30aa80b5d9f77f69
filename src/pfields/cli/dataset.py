"""``pfields dataset``: training pairs from panoramas (the job is ``pfields.dataset``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..cameras import Pinhole
from ..dataset import DatasetConfig, run
from ..errors import PFieldsError
from ..panorama import PRESETS, samplable_models
from ._common import add_command, parse_size

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``dataset`` sub-command."""
    parser = add_command(
        subparsers,
        "dataset",
        examples=(
            "  pfields dataset panoramas/ out/ --views-per-panorama 8 --size 320x320 --workers 0\n"
            "  pfields dataset panoramas/ out/ --model unified --preset training --seed 1\n"
        ),
        help="training pairs (views and exact Perspective Fields) from panoramas",
        description=(
            "Render views of every 2:1 equirectangular panorama in PANORAMA_DIR with cameras "
            "drawn from the paper's distribution; write the images, field files and a "
            "manifest (manifest.jsonl) to OUT_DIR. Deterministic for a seed, resumable."
        ),
    )
    parser.add_argument("panorama_dir", metavar="PANORAMA_DIR", help="folder of panoramas")
    parser.add_argument("out_dir", metavar="OUT_DIR", help="output folder (resumed if present)")
    parser.add_argument("--views-per-panorama", type=int, default=4, metavar="N", help="default 4")
    parser.add_argument(
        "--size",
        type=parse_size,
        default=(320, 320),
        metavar="WxH",
        help="view size, default 320x320",
    )
    parser.add_argument(
        "--model", choices=samplable_models(), help=f"camera model, default {Pinhole.model}"
    )
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="training",
        help="camera distribution, default training (roll ±45°, pitch ±90°, vfov 30–120°)",
    )
    parser.add_argument("--seed", type=int, default=0, help="default 0")
    parser.add_argument("--workers", type=int, default=1, help="processes (0: every core)")
    parser.add_argument(
        "--interpolation", choices=("nearest", "linear", "cubic"), help="default linear"
    )
    parser.add_argument(
        "--field-dtype", choices=("float32", "float64"), default="float32", help="default float32"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=_main, model=Pinhole.model, interpolation="linear")


def _main(args: argparse.Namespace) -> int:
    if args.views_per_panorama < 1:
        sys.stderr.write("pfields dataset: --views-per-panorama must be ≥ 1\n")
        return 2
    if args.seed < 0 or args.workers < 0:
        sys.stderr.write("pfields dataset: --seed and --workers must be ≥ 0\n")
        return 2
    config = DatasetConfig(
        views_per_panorama=args.views_per_panorama,
        width=args.size[0],
        height=args.size[1],
        model=args.model,
        preset=args.preset,
        seed=args.seed,
        interpolation=args.interpolation,
        field_dtype=args.field_dtype,
    )
    try:
        summary = run(
            args.panorama_dir, args.out_dir, config, workers=args.workers, progress=not args.quiet
        )
    except PFieldsError as error:
        sys.stderr.write(f"pfields dataset: {error}\n")
        return 2
    return 1 if summary.failed else 0
