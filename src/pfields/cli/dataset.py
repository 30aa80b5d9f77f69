"""``pfields dataset``: training pairs from panoramas (the job is ``pfields.dataset``).

Exit status: 0 every panorama was used; 1 some were skipped (each named on stderr and in
``failed.jsonl``); 2 bad arguments or settings, a folder in use by another run, a folder
that cannot be read or written (permissions, not a folder, disk full), not enough memory;
130 Ctrl-C, 143 SIGTERM (finished views are kept: run the same command again to resume).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..cameras import Pinhole
from ..dataset import FIELD_FORMATS, IMAGE_FORMATS, DatasetConfig, generate
from ..panorama import PRESETS, samplable_models
from ..runner import allow_fork
from ._common import EXIT_STATUS, add_command, parse_size
from ._jobs import add_executor_arguments, executor_from, run_job

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``dataset`` sub-command."""
    parser = add_command(
        subparsers,
        "dataset",
        examples=(
            "  pfields dataset panoramas/ out/ --views-per-panorama 8 --size 320x320 --workers 0\n"
            "  pfields dataset panoramas/ out/ --model unified --preset training --seed 1\n"
            "  pfields dataset scenes/ out/ --recursive --fields compact --views-per-panorama 16\n"
            "  pfields dataset s3://bucket/panos s3://bucket/set --scheduler tcp://head:8786\n"
        ),
        help="training pairs (views and exact Perspective Fields) from panoramas",
        description=(
            "Render views of every 2:1 equirectangular panorama in PANORAMAS with cameras "
            "drawn from the paper's distribution; write the images, the fields and a "
            "manifest (manifest.jsonl) to OUT. Deterministic for a seed, resumable, "
            "extendable with more views. PANORAMAS and OUT may be fsspec URLs "
            "(s3://bucket/set, memory://set). Ctrl-C (130) or SIGTERM (143) stop it at once, "
            "keeping finished views; the same command resumes."
        ),
    )
    parser.add_argument("panorama_dir", metavar="PANORAMAS", help="folder (or URL) of panoramas")
    parser.add_argument("out_dir", metavar="OUT", help="output folder or URL (resumed if present)")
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
    add_executor_arguments(parser)
    parser.add_argument("--recursive", action="store_true", help="find panoramas in subfolders too")
    parser.add_argument(
        "--fields",
        choices=FIELD_FORMATS,
        default="npz",
        help="field storage: npz (exact, default), compact (16-bit PNG, ≤ 0.003°), none "
        "(recomputed from the manifest's camera on load)",
    )
    parser.add_argument(
        "--image-format",
        choices=IMAGE_FORMATS,
        default="png",
        help="png (8/16 bits; float panoramas clipped to [0, 1]) or exr (float32, needs "
        "openexr); default png",
    )
    parser.add_argument(
        "--retry-failed",
        action="store_true",
        help="try again the panoramas failed.jsonl lists (skipped otherwise)",
    )
    parser.add_argument(
        "--interpolation", choices=("nearest", "linear", "cubic"), help="default linear"
    )
    parser.add_argument(
        "--field-dtype", choices=("float32", "float64"), default="float32", help="default float32"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=_main, model=Pinhole.model, interpolation="linear")


def _main(args: argparse.Namespace) -> int:
    from .._opencv import opencv

    opencv()  # every view is rendered and written with OpenCV: say so before any work
    config = DatasetConfig(
        views_per_panorama=args.views_per_panorama,
        width=args.size[0],
        height=args.size[1],
        model=args.model,
        preset=args.preset,
        seed=args.seed,
        interpolation=args.interpolation,
        field_dtype=args.field_dtype,
        fields=args.fields,
        image_format=args.image_format,
    )

    def job() -> int:
        with executor_from(args) as executor:
            # Nothing here has run OpenCV's threads yet: local workers are forked from
            # this process, with its imports, instead of a fork server importing again.
            allow_fork()
            summary = generate(
                config,
                args.panorama_dir,
                args.out_dir,
                executor=executor,
                workers=args.workers,
                recursive=args.recursive,
                retry_failed=args.retry_failed,
                progress=not args.quiet,
            )
        for line in summary.report():
            sys.stderr.write(f"pfields dataset: {line}\n")
        return EXIT_STATUS["some failed"] if summary.failed else EXIT_STATUS["ok"]

    return run_job("dataset", job)
