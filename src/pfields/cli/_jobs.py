"""What the long-running commands (``dataset``, ``evaluate``) add to ``main``'s handling.

[`pfields.cli.main`][pfields.cli.main] maps every failure to one line and a status
(``EXIT_STATUS``). A job adds: ``--workers`` / ``--scheduler`` (a Dask cluster), and, when
it is stopped, one line saying that finished work is kept, with status 130 (Ctrl-C) or
143 (``SIGTERM``, raised as [`Terminated`][pfields.runner.workers.Terminated] while a job
runs).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import concurrent.futures.process
import contextlib
import logging
import sys
from collections.abc import Callable, Iterator

from ..errors import InvalidInputError, PFieldsError
from ..runner import Terminated, exit_status
from ._common import EXIT_STATUS

__all__ = ["add_executor_arguments", "executor_from", "run_job"]


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``."""
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="local processes (default 1: this one; 0: one per core); started only when "
        "there is enough work",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster (tcp://host:8786) instead of local processes; needs "
        "pfields[cluster], and the workers must reach the same paths or URLs",
    )


#: The loggers a Dask client writes to.
_CLUSTER_LOGS = ("tornado", "distributed")


@contextlib.contextmanager
def executor_from(args: argparse.Namespace) -> Iterator[concurrent.futures.Executor | None]:
    """The executor ``--scheduler`` names (a Dask client's), or None for local work."""
    if args.workers < 0:
        raise InvalidInputError(f"--workers must be ≥ 0; got {args.workers}")
    if args.scheduler is None:
        yield None
        return
    try:
        import distributed
    except ImportError as error:
        raise PFieldsError(
            "--scheduler needs Dask's distributed package (pip install 'pfields[cluster]')"
        ) from error
    try:
        client = distributed.Client(args.scheduler, timeout=10)  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as error:
        raise PFieldsError(f"cannot reach the Dask scheduler {args.scheduler} ({error})") from error
    # A stop cancels queued work: tornado and distributed then log the cancelled transfers
    # as warnings and tracebacks, also after close. The command's one line says what
    # happened, and a task's failure reaches it as the future's exception, so their logs
    # are off for the rest of the command.
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in _CLUSTER_LOGS]
    for name in (*_CLUSTER_LOGS, *names):  # distributed sets levels on children too
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    try:
        yield client.get_executor()  # type: ignore[no-untyped-call]
    finally:
        client.close()  # type: ignore[no-untyped-call]


def run_job(command: str, job: Callable[[], int]) -> int:
    """Run ``job()``; a stop becomes one line and 130/143, the rest is ``main``'s to map."""
    try:
        return job()
    except KeyboardInterrupt as stop:
        _say(f"pfields {command}: interrupted (Ctrl-C); finished work is kept, run again to resume")
        return exit_status(stop)
    except Terminated as stop:
        _say(
            f"pfields {command}: stopped by signal {stop.signum}; finished work is kept, run "
            "again to resume"
        )
        return exit_status(stop)
    except concurrent.futures.process.BrokenProcessPool:
        _say(
            f"pfields {command}: error: a worker process died (out of memory?); finished work "
            "is kept"
        )
        return EXIT_STATUS["usage"]


def _say(line: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        print(line, file=sys.stderr, flush=True)
