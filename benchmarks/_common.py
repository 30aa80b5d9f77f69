"""Shared helpers for the benchmark scripts: timing, memory, the machine line, bytecode."""

from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np


def median_ms(fn: Callable[[], object], repeat: int = 7, warmup: int = 1) -> float:
    """Median wall-clock time of ``fn()`` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def peak_mib(fn: Callable[[], object]) -> float:
    """Peak memory allocated by ``fn()`` (NumPy arrays included), in MiB."""
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 2**20


def machine() -> str:
    """One line naming the machine and the versions."""
    return (
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"NumPy {np.__version__}"
    )


def table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table."""
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    lines = ["| " + " | ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)) + " |"]
    lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    lines += [
        "| " + " | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in rows
    ]
    return "\n".join(lines)


def numpy_route(function: Callable[[], object]) -> Callable[[], object]:
    """``function`` with pfields' compiled kernels switched off (``PFIELDS_COMPILED=0``)."""
    from pfields import _compiled

    def run() -> object:
        with _compiled.numpy_routes():
            return function()

    return run


def on_threads(count: int, function: Callable[[], object]) -> Callable[[], object]:
    """``function`` with pfields' compiled kernels on ``count`` threads (``set_num_threads``)."""
    from pfields import _compiled

    def run() -> object:
        _compiled.set_num_threads(count)
        try:
            return function()
        finally:
            _compiled.set_num_threads(None)

    return run


def compiled_route() -> str:
    """Whether pfields' compiled kernels (numba) are in use, on how many threads: for the
    tables' first line."""
    from pfields import _compiled
    from pfields.cameras._grid import KERNELS

    if KERNELS.module() is None:
        return "compiled kernels: not in use (numba missing or PFIELDS_COMPILED=0)"
    import numba

    count = _compiled.get_num_threads()
    threads = "one thread" if count == 1 else f"{count} threads (bands of rows)"
    return f"compiled kernels: numba {numba.__version__}, {threads}"


#: Where the benchmark keeps the bytecode of every module its commands import, when the
#: environment asks Python not to write ``__pycache__`` (``PYTHONDONTWRITEBYTECODE``).
PYCACHE = Path(tempfile.gettempdir()) / f"pfields-bench-pycache-{os.getuid()}"


def cache_bytecode() -> None:
    """Run with the bytecode cached, as an installed package is (re-executes this script).

    Where ``PYTHONDONTWRITEBYTECODE`` is set (this project's sessions set it) and the source
    tree has no ``__pycache__``, every command compiled pfields' ~100 modules again:
    ~40 % of its start-up, which no installed copy pays (pip compiles at install; an
    editable one compiles on its first import). The script then runs itself again with
    the bytecode in ``PYCACHE`` (``PYTHONPYCACHEPREFIX``; nothing is written into the
    tree), and so do the commands and the workers it starts — those of another source
    tree (``--baseline``: 0.1.0, main) too, so a comparison stays fair. Used by
    ``dataset.py`` and ``evaluate.py`` (their ``--no-bytecode-cache`` skips it); a script
    runs each command once untimed first, which fills the cache.
    """
    if not sys.flags.dont_write_bytecode and "PYTHONDONTWRITEBYTECODE" not in os.environ:
        return
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)  # -X … kept


def bytecode_line() -> str:
    """Whether the runs compile their modules on every start (the first line of output)."""
    if sys.flags.dont_write_bytecode:
        return "bytecode: not cached (every process compiles pfields again, as before session 32)"
    prefix = sys.pycache_prefix
    where = f"in {prefix}" if prefix else "in __pycache__"
    return f"bytecode: cached {where}, as an installed package (--no-bytecode-cache: not)"


def callgrind_parts(arguments: list[str]) -> list[int]:
    """Instructions of each part of ``python ARGUMENTS`` under callgrind, in order.

    The child marks the parts by calling ``os.getpriority`` (callgrind dumps its counts
    before each such call, ``--dump-before=getpriority``), so part ``k`` is what ran
    between the ``k``-th mark and the next. Load-independent, unlike a timer.
    """
    import subprocess

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        command = ["valgrind", "--tool=callgrind", "--dump-before=getpriority"]
        command += [f"--callgrind-out-file={out}", sys.executable, *arguments]
        subprocess.run(command, check=True, capture_output=True)
        parts = sorted(Path(tmp).glob("cg.out.*"), key=lambda p: int(p.name.rsplit(".", 1)[1]))
        totals = []
        for part in parts:
            for line in part.read_text().splitlines():
                if line.startswith(("summary:", "totals:")):
                    totals.append(int(line.split()[1]))
                    break
    return totals
