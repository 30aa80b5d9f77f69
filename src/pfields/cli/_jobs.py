"""What the long-running commands (``dataset``, ``evaluate``) share: executors and exit codes.

Exit status of those commands:

| status | meaning |
|---|---|
| 0 | everything was done |
| 1 | done, but some inputs were skipped (each named on stderr) |
| 2 | bad arguments or settings, a folder in use by another run |
| 3 | input or output unreadable or unwritable (permissions, not a folder), out of memory |
| 130 / 143 | stopped by Ctrl-C (SIGINT) / SIGTERM; finished work is kept |
"""

from __future__ import annotations

import argparse
import concurrent.futures
import concurrent.futures.process
import contextlib
import os
import sys
from collections.abc import Callable, Iterator

from ..errors import PFieldsError
from ..runner import Terminated, exit_status

__all__ = ["USAGE", "add_executor_arguments", "executor_from", "run_job"]

#: Exit status for bad arguments or settings.
USAGE = 2
#: Exit status for input/output or memory failures.
IO_FAILURE = 3


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``."""
    parser.add_argument(
        "--workers", type=int, default=1, metavar="N", help="local processes (0: one per core)"
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a Dask scheduler (tcp://host:8786) to run on instead of local processes; "
        "needs pfields[cluster], and the workers must reach the same paths or URLs",
    )


@contextlib.contextmanager
def executor_from(args: argparse.Namespace) -> Iterator[concurrent.futures.Executor | None]:
    """The executor ``--scheduler`` names (a Dask client's), or None for local work."""
    if args.scheduler is None:
        yield None
        return
    try:
        from distributed import Client
    except ImportError as error:
        raise PFieldsError(
            "--scheduler needs Dask's distributed package (pip install 'pfields[cluster]')"
        ) from error
    try:
        client = Client(args.scheduler, timeout=10)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as error:
        raise PFieldsError(f"cannot reach the Dask scheduler {args.scheduler} ({error})") from error
    try:
        yield client.get_executor()  # type: ignore[no-untyped-call]
    finally:
        client.close()  # type: ignore[no-untyped-call]


def run_job(command: str, job: Callable[[], int]) -> int:
    """Run ``job()``; map every expected failure to one line on stderr and an exit status."""
    try:
        return job()
    except KeyboardInterrupt as stop:
        _say(command, "interrupted (Ctrl-C); finished work is kept, run again to resume")
        return exit_status(stop)
    except Terminated as stop:
        _say(
            command, f"stopped by signal {stop.signum}; finished work is kept, run again to resume"
        )
        return exit_status(stop)
    except PFieldsError as error:
        _say(command, str(error))
        return USAGE
    except MemoryError:
        _say(command, "out of memory (try smaller views or fewer --workers)")
        return IO_FAILURE
    except BrokenPipeError:
        # stdout was closed early (| head): stop quietly, and let Python's final flush of
        # stdout go to /dev/null instead of failing once more
        devnull = os.open(os.devnull, os.O_WRONLY)
        with contextlib.suppress(OSError, ValueError):
            os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return 0
    except concurrent.futures.process.BrokenProcessPool:
        _say(command, "a worker process died (out of memory?); finished work is kept")
        return IO_FAILURE
    except OSError as error:
        where = f" {error.filename}" if error.filename else ""
        _say(command, f"cannot read or write{where}: {error.strerror or error}")
        return IO_FAILURE


def _say(command: str, message: str) -> None:
    sys.stderr.write(f"pfields {command}: {message}\n")
    sys.stderr.flush()
