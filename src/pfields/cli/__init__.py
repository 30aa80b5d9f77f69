"""The ``pfields`` command: one sub-command per module in this package.

Each sub-command module defines ``register(subparsers)``, which adds its parser and sets
``func`` (called with the parsed arguments, returning an exit status).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

__all__ = ["main", "parse_size"]

#: Sub-command modules, in the order ``pfields --help`` lists them.
COMMANDS: tuple[str, ...] = ("demo", "calibrate", "evaluate", "dataset")


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``WIDTHxHEIGHT`` (e.g. ``320x240``) for ``--size`` options."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as error:
        raise argparse.ArgumentTypeError(
            f"size must be WIDTHxHEIGHT, e.g. 320x240; got {text!r}"
        ) from error
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive; got {text!r}")
    return w, h


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="pfields", description="Perspective Fields: exact geometry for camera calibration."
    )
    parser.add_argument("--version", action="version", version=f"pfields {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    status: int = args.func(args)
    return status
