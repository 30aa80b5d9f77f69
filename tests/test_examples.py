"""Every example script runs (in this process, quickly, no downloads) and writes its files."""

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: Scripts owned elsewhere that need optional extras (the torch layer's training demo).
SKIP = {"train_tiny.py"}
#: Scripts of the torch layer, run where torch is installed (CI's torch step).
NEEDS_TORCH = {"calibration_layer.py", "gpu_targets.py"}
SCRIPTS = sorted(
    p for p in EXAMPLES.glob("*.py") if not p.name.startswith("_") and p.name not in SKIP
)


def test_examples_exist():
    names = {p.name for p in SCRIPTS}
    expected = {"conventions.py", "fisheye.py", "retrieval.py", "rain.py", "sliding_window.py"}
    assert expected <= names


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_example_runs_and_writes_into_the_given_directory(script, tmp_path, monkeypatch, capsys):
    if script.name in NEEDS_TORCH:
        pytest.importorskip("torch")
    out = tmp_path / "out"
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(script), str(out)])
    code = 0
    try:
        runpy.run_path(str(script), run_name="__main__")
    except SystemExit as stop:
        code = stop.code
    assert code in (None, 0), capsys.readouterr().err[-3000:]
    written = [p for p in out.rglob("*") if p.is_file()]
    assert written, f"{script.name} wrote nothing into {out}"
    # Nothing leaks into the working directory (all output goes where it was asked).
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
