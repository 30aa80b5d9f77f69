"""Shared helpers for the benchmark scripts: timing, memory and the machine line."""

from __future__ import annotations

import os
import platform
import statistics
import time
import tracemalloc
from collections.abc import Callable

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
    """``function`` with pfields' compiled kernels on ``count`` threads (``set_threads``)."""
    from pfields import _compiled

    def run() -> object:
        _compiled.set_threads(count)
        try:
            return function()
        finally:
            _compiled.set_threads(None)

    return run


def compiled_route() -> str:
    """Whether pfields' compiled kernels (numba) are in use, on how many threads: for the
    tables' first line."""
    from pfields import _compiled
    from pfields.cameras._grid import KERNELS

    if KERNELS.module() is None:
        return "compiled kernels: not in use (numba missing or PFIELDS_COMPILED=0)"
    import numba

    count = _compiled.threads()
    threads = "one thread" if count == 1 else f"{count} threads (bands of rows)"
    return f"compiled kernels: numba {numba.__version__}, {threads}"
