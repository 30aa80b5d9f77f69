"""The shared handling of main(): help, exit statuses, one line per failure, never a traceback."""

import argparse

import pytest

import pfields as pf
from pfields import cli
from pfields.cli import COMMANDS, EXIT_STATUS, main


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_examples_and_exit_statuses_in_its_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    assert "examples:\n  pfields " + command in text
    assert "exit status:" in text
    assert "141  output closed early" in text


def test_no_command_prints_the_help_and_returns_2(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err


def raising(error):
    def func(args: argparse.Namespace) -> int:
        raise error

    return func


def _chained_import_error(module):
    """An ImportError raised ``from`` the missing module's one, as pfields.torch raises it."""
    try:
        try:
            raise ModuleNotFoundError(f"No module named {module!r}", name=module)
        except ModuleNotFoundError as error:
            raise ImportError(f"pfields needs {module}") from error
    except ImportError as outer:
        return outer


def test_a_missing_dependency_is_a_pfields_error_and_an_import_error():
    error = pf.MissingDependencyError("needs OpenCV", extra="opencv")
    assert isinstance(error, pf.PFieldsError)
    assert isinstance(error, ImportError)
    assert error.extra == "opencv"


@pytest.fixture
def patched(monkeypatch):
    """Run ``pfields field`` with its function replaced."""

    def run(error):
        monkeypatch.setattr("pfields.cli.field.run", raising(error))
        return main(["field"])

    return run


@pytest.mark.parametrize(
    ("error", "status", "line"),
    [
        (pf.InvalidInputError("vfov_deg must lie in (0, 180)"), 2, "error: vfov_deg must lie"),
        (FileNotFoundError(2, "No such file or directory", "x.png"), 2, "x.png: No such file"),
        (PermissionError(13, "Permission denied", "/out"), 2, "/out: Permission denied"),
        (MemoryError(), 2, "not enough memory"),
        (KeyboardInterrupt(), 130, "pfields field: interrupted"),
        (RuntimeError("boom"), 3, "internal error: RuntimeError: boom — a bug in pfields"),
        (ZeroDivisionError("x"), 3, "PFIELDS_DEBUG=1 shows the traceback"),
        (pf.MissingDependencyError("needs OpenCV", extra="opencv"), 2, "field: needs OpenCV"),
        (
            _chained_import_error("torch"),
            2,
            'needs torch: install it with pip install "pfields[torch]"',
        ),
        (ModuleNotFoundError("x", name="OpenEXR"), 2, '"pfields[exr]"'),
        (ModuleNotFoundError("x", name="dask.distributed"), 2, '"pfields[cluster]"'),
        # a module pfields always has, or no module at all: a bug, not an extra
        (
            ModuleNotFoundError("no numpy.x", name="numpy.x"),
            3,
            "internal error: ModuleNotFoundError",
        ),
        (ImportError("cannot import name 'y'"), 3, "internal error: ImportError"),
    ],
)
def test_failures_are_one_line_and_a_status(patched, capsys, error, status, line):
    assert patched(error) == status
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1
    assert captured.err.startswith("pfields field: ")
    assert line in captured.err
    assert "Traceback" not in captured.err


def test_pfields_debug_shows_the_traceback_of_internal_errors(patched, monkeypatch):
    monkeypatch.setenv("PFIELDS_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        patched(RuntimeError("boom"))


def test_a_broken_pipe_is_quiet(patched, capsys):
    assert patched(BrokenPipeError()) == EXIT_STATUS["broken pipe"] == 141
    assert capsys.readouterr().err == ""


def test_the_exit_statuses_are_documented():
    text = cli._common.EXIT_HELP
    for status in EXIT_STATUS.values():
        assert f"\n  {status} " in text


class Terminal:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_progress_is_drawn_on_terminals_only():
    from pfields.cli._common import Progress

    terminal = Terminal(True)
    progress = Progress(3, "files", enabled=True, stream=terminal)
    progress.advance()
    assert terminal.text.startswith("\r\033[K[1/3] ")
    assert terminal.text.endswith(" files/s")
    progress.clear()
    assert terminal.text.endswith("\r\033[K")
    for tty, enabled, total in ((False, True, 3), (True, False, 3), (True, True, 1)):
        quiet = Terminal(tty)
        progress = Progress(total, "files", enabled=enabled, stream=quiet)
        progress.advance()
        progress.clear()
        assert quiet.text == ""
