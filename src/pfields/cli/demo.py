"""``pfields demo``: the main job on built-in data (see ``pfields.demo``)."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import add_command, parse_size

__all__ = ["register"]


def register(subparsers: Any) -> None:
    """Add the ``demo`` sub-command."""
    parser = add_command(
        subparsers,
        "demo",
        examples="  pfields demo --out pfields-demo --size 320x240\n",
        help="render views of the built-in panorama, draw their fields, recover the cameras",
        description=(
            "Render views with several camera models from the built-in synthetic panorama, "
            "draw their Perspective Fields, recover the cameras from noisy fields with "
            "calibrate, write a PNG contact sheet and print true vs recovered parameters."
        ),
    )
    parser.add_argument(
        "--out", default="pfields-demo", help="output folder (default: %(default)s)"
    )
    parser.add_argument(
        "--size", type=parse_size, default=(320, 240), help="view size WxH (default: 320x240)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the scene and noise")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from ..demo import run_demo

    width, height = args.size
    rows = run_demo(args.out, width=width, height=height, seed=args.seed)
    return 0 if all(row.success for row in rows) else 1
