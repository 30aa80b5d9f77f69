"""The ``pfields`` command: one sub-command per module in this package.

Each sub-command module defines ``register(subparsers)``, which adds its parser (with
[`add_command`][pfields.cli._common.add_command]) and sets ``func`` (called with the
parsed arguments, returning an exit status). [`main`][pfields.cli.main] maps every expected
failure to one line on stderr and an exit status (``EXIT_STATUS``); no command ends in a
traceback (``PFIELDS_DEBUG=1`` shows the traceback of an internal error).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence

from ..errors import MissingDependencyError, PFieldsError
from ._common import EXIT_STATUS, parse_size

__all__ = ["EXIT_STATUS", "main", "parse_size"]

#: Sub-command modules, in the order ``pfields --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "demo",
    "models",
    "field",
    "render",
    "reproject",
    "draw",
    "calibrate",
    "evaluate",
    "dataset",
)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered, or only ``command``.

    A run of one command registers only its own (``main`` does): the other commands'
    modules (calibration, evaluation, interop: a third of the command's start-up) are
    not imported.
    """
    from .. import __version__
    from ._common import EXIT_HELP

    parser = argparse.ArgumentParser(
        prog="pfields",
        description="Perspective Fields: exact geometry for camera calibration.",
        epilog=f"Run 'pfields COMMAND --help' for a command's options and examples.\n\n{EXIT_HELP}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"pfields {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if command is None or name == command:
            importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (see ``EXIT_STATUS``).

    ``--help`` and argument errors leave through ``SystemExit`` as argparse does (status 0
    and 2); everything else returns.
    """
    command = "pfields"
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv[0] if argv and argv[0] in COMMANDS else None)
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_help(sys.stderr)
            return EXIT_STATUS["usage"]
        command = f"pfields {args.command}"
        status: int = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
        return status
    except BrokenPipeError:
        _discard_stdout()
        return EXIT_STATUS["broken pipe"]
    except KeyboardInterrupt:
        _say(f"{command}: interrupted")
        return EXIT_STATUS["interrupted"]
    except MemoryError:
        _say(f"{command}: error: not enough memory (try a smaller size or fewer workers)")
        return EXIT_STATUS["usage"]
    except MissingDependencyError as error:  # an optional package (OpenCV) not installed
        _say(f"{command}: {_describe(error)}")
        return EXIT_STATUS["usage"]
    except ImportError as error:
        missing = _missing_module(error)
        if missing is None:
            return _internal(command, error)
        module, extra = missing
        _say(f'{command}: needs {module}: install it with pip install "pfields[{extra}]"')
        return EXIT_STATUS["usage"]
    except (PFieldsError, OSError) as error:  # bad input, missing files, permissions
        _say(f"{command}: error: {_describe(error)}")
        return EXIT_STATUS["usage"]
    except Exception as error:
        return _internal(command, error)


def _internal(command: str, error: Exception) -> int:
    """Report a bug in one line (``PFIELDS_DEBUG=1``: raise it, with its traceback)."""
    if os.environ.get("PFIELDS_DEBUG"):
        raise error
    _say(
        f"{command}: internal error: {type(error).__name__}: {_describe(error)} — a bug in "
        "pfields; please report it (PFIELDS_DEBUG=1 shows the traceback)"
    )
    return EXIT_STATUS["internal"]


#: The pfields extra (pyproject.toml) that installs each optional top-level module.
OPTIONAL_MODULES: dict[str, str] = {
    "cv2": "opencv",
    "torch": "torch",
    "dask": "cluster",
    "distributed": "cluster",
    "fsspec": "cluster",
    "OpenEXR": "exr",
    "hypothesis": "testing",
}


def _missing_module(error: ImportError) -> tuple[str, str] | None:
    """The missing optional module of ``error`` and its extra (None: not an optional one)."""
    cause: BaseException | None = error
    while cause is not None:  # pfields' own ImportErrors chain the original one
        if isinstance(cause, ImportError) and cause.name:
            module = cause.name.split(".")[0]
            extra = OPTIONAL_MODULES.get(module)
            return None if extra is None else (module, extra)
        cause = cause.__cause__
    return None


def _describe(error: BaseException) -> str:
    """One line: an OSError as ``path: reason``, a pfields error as its message."""
    if isinstance(error, OSError) and error.strerror:
        where = f"{error.filename}: " if error.filename else ""
        return f"{where}{error.strerror}"
    return " ".join(str(error).split()) or type(error).__name__


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):  # stderr closed too
        print(line, file=sys.stderr, flush=True)


def _discard_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # stdout without a descriptor (tests)
        pass
