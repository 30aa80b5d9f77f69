"""Benchmark ``import pfields`` against ``import numpy``: ``python benchmarks/import_time.py``.

Each run is a fresh interpreter with ``-X importtime``; the figure is the cumulative
import time of the top-level package (numpy's includes everything numpy imports;
pfields' includes numpy). The two imports take turns, ``--repeat`` times each, with
the bytecode cache as an installed package has it (a warmed ``PYTHONPYCACHEPREFIX``) and
without one (``PYTHONDONTWRITEBYTECODE=1`` on a source checkout: every module of pfields
is compiled on every import; numpy's installed ``.pyc`` files are used either way).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile


def import_ms(module: str, env: dict[str, str]) -> float:
    """Cumulative ``-X importtime`` of ``module`` in a fresh interpreter, ms."""
    result = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", f"import {module}"],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    for line in reversed(result.stderr.splitlines()):
        parts = [p.strip() for p in line.split("|")]
        if len(parts) == 3 and parts[2] == module:
            return int(parts[1]) / 1e3
    raise RuntimeError(f"no import time for {module}")


def measure(env: dict[str, str], repeat: int) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {"numpy": [], "pfields": []}
    for _ in range(repeat):
        for module, values in times.items():
            values.append(import_ms(module, env))
    return times


def main(repeat: int) -> None:
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"Python {sys.version.split()[0]}, {repeat} runs each, taking turns; uptime: {load}\n")
    print("| bytecode | numpy median (min) ms | pfields median (min) ms | ratio median (min) |")
    print("|---|---:|---:|---:|")
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as cache:
        cached = {**base, "PYTHONPYCACHEPREFIX": cache}
        import_ms("pfields", cached)  # warm the cache
        modes = {
            "cached (installed package)": cached,
            "none (PYTHONDONTWRITEBYTECODE=1)": {**base, "PYTHONDONTWRITEBYTECODE": "1"},
        }
        for name, env in modes.items():
            t = measure(env, repeat)
            ratios = [p / n for p, n in zip(t["pfields"], t["numpy"], strict=True)]
            print(
                f"| {name} | {statistics.median(t['numpy']):.1f} ({min(t['numpy']):.1f}) "
                f"| {statistics.median(t['pfields']):.1f} ({min(t['pfields']):.1f}) "
                f"| {statistics.median(ratios):.2f} ({min(t['pfields']) / min(t['numpy']):.2f}) |"
            )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    main(parser.parse_args().repeat)
