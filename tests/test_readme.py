"""The README's code runs as written, and it gives exactly two set-up commands."""

import re
from pathlib import Path

README = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")


def test_readme_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "field.png").exists()


def test_readme_has_exactly_two_setup_commands():
    setup = README.split("## Set up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)```", setup, re.S)
    assert len(commands) == 2
    assert "pfields demo" in commands[0]
    assert commands[1].strip() == "python -m pytest"
    # the first is one command over two lines (a line ending in && continues): create a
    # venv, activate it, install with the dev extras, run the demo
    assert " ".join(commands[0].split()) == (
        'python -m venv .venv && . .venv/bin/activate && pip install -e ".[dev]" && pfields demo'
    )
