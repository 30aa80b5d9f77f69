"""The fuzz suite's profiles and shared files.

``PFIELDS_FUZZ=ci`` (the default) runs a few examples of every fuzz test, derandomised,
on every test run; ``PFIELDS_FUZZ=deep`` runs at least 1,000 examples of each (see
docs/reliability.md). ``PFIELDS_FUZZ_SURVEY=out.json`` records escapes instead of failing
on the first, and writes them with the number of examples per function.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from harness import SURVEY
from hostile import FILES, Files


@pytest.fixture(scope="session", autouse=True)
def fuzz_files(tmp_path_factory: pytest.TempPathFactory):
    """The files paths point at, and a scratch working directory for relative paths."""
    root = tmp_path_factory.mktemp("fuzz")
    FILES[:] = [Files.make(root)]
    work = root / "cwd"
    work.mkdir()
    before = Path.cwd()
    os.chdir(work)
    try:
        yield FILES[0]
    finally:
        os.chdir(before)


def pytest_runtest_logfinish(nodeid: str, location: tuple[str, int | None, str]) -> None:
    SURVEY.write()  # after every test: a long survey that is stopped keeps its counts


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    SURVEY.write()


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    if SURVEY.examples:
        total = sum(SURVEY.examples.values())
        terminalreporter.write_line(
            f"fuzz ({os.environ.get('PFIELDS_FUZZ', 'ci')}): {total} calls of "
            f"{len(SURVEY.examples)} public callables; {len(SURVEY.escapes)} escape signatures"
        )
