"""A plain ``pip install pfields`` (no OpenCV): every command works or says what to install.

Each command runs in a subprocess whose import system cannot find ``cv2`` (a
``sitecustomize`` that hides it from ``PathFinder``, as in an environment with no OpenCV
wheel). A command that needs OpenCV must stop with one line naming ``pfields[opencv]`` and
exit status 2; none may end in "internal error" or a traceback.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pfields as pf
from pfields.cli import COMMANDS

HINT = 'pip install "pfields[opencv]"'

BLOCKER = """\
import importlib.machinery as _machinery

_find = _machinery.PathFinder.find_spec
_machinery.PathFinder.find_spec = classmethod(
    lambda cls, name, *args: None if name.split(".")[0] == "cv2" else _find(name, *args)
)
"""


@pytest.fixture(scope="module")
def no_opencv_env(tmp_path_factory):
    """The environment of a subprocess that cannot import cv2 (and imports this pfields)."""
    site = tmp_path_factory.mktemp("no_opencv_site")
    (site / "sitecustomize.py").write_text(BLOCKER, encoding="utf-8")
    src = Path(pf.__file__).resolve().parents[1]
    paths = [str(site), str(src), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    env.pop("PFIELDS_DEBUG", None)
    return env


@pytest.fixture(scope="module")
def run_without_opencv(no_opencv_env):
    """``run(*args, cwd)``: ``python -m pfields ARGS`` with cv2 hidden."""

    def run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "pfields", *args],
            capture_output=True,
            text=True,
            check=False,
            timeout=300,
            env=no_opencv_env,
            cwd=cwd,
        )

    return run


@pytest.mark.parametrize("hidden", [False, True])
def test_the_blocker_hides_opencv(no_opencv_env, hidden):
    # the premise of every test here: with the blocker the subprocess has no cv2 (and
    # without it, this environment has one)
    env = (
        no_opencv_env
        if hidden
        else {**no_opencv_env, "PYTHONPATH": os.environ.get("PYTHONPATH", "")}
    )
    code = "import importlib.util as u, pfields; print(u.find_spec('cv2') is None)"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
        env=env,
    )
    assert out.stdout.strip() == str(hidden)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_its_help(run_without_opencv, tmp_path, command):
    result = run_without_opencv(command, "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert f"usage: pfields {command}" in result.stdout


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A field file, a camera file, a panorama and a photo, written with OpenCV here."""
    root = tmp_path_factory.mktemp("no_opencv_files")
    camera = pf.Pinhole.from_degrees(48, 32, vfov_deg=62, roll_deg=-7, pitch_deg=11)
    pf.save_field(root / "field.npz", pf.perspective_field(camera), camera=camera)
    (root / "fields").mkdir()
    pf.save_field(root / "fields" / "a.npz", pf.perspective_field(camera), camera=camera)
    (root / "camera.json").write_text(json.dumps(pf.dict_from_camera(camera)), encoding="utf-8")
    pf.write_image(root / "pano.png", pf.synthetic_panorama(64, 32, seed=1))
    (root / "panos").mkdir()
    pf.write_image(root / "panos" / "p.png", pf.synthetic_panorama(64, 32, seed=1))
    pf.write_image(root / "photo.png", pf.synthetic_panorama(48, 32, seed=1)[:, :48])
    return root


#: Every command with work that needs no OpenCV: it must succeed.
WORKS = {
    "demo": ["demo", "--out", "demo", "--size", "64x48"],
    "field": ["field", "--size", "32x24", "--out", "f.npz"],
    "calibrate": ["calibrate", "field.npz"],
    "evaluate": ["evaluate", "fields", "fields"],
    "models": ["models"],
}
#: Every command with work that needs OpenCV: it must say so in one line, exit 2.
NEEDS = {
    "field --picture": ["field", "--size", "32x24", "--picture", "f.png"],
    "render": ["render", "pano.png", "--size", "32x24", "--out", "view.png"],
    "reproject": [
        "reproject",
        "photo.png",
        "--camera",
        "camera.json",
        "--to",
        "upright",
        "--out",
        "r.png",
    ],
    "draw": ["draw", "photo.png", "field.npz", "--out", "d.png"],
    "dataset": ["dataset", "panos", "set", "--size", "32x24", "--quiet"],
}


def test_every_command_is_covered():
    named = {args[0] for args in (*WORKS.values(), *NEEDS.values())}
    assert named == set(COMMANDS)


@pytest.mark.parametrize("name", sorted(WORKS))
def test_a_command_that_needs_no_opencv_works(run_without_opencv, files, name):
    result = run_without_opencv(*WORKS[name], cwd=files)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "internal error" not in result.stderr
    assert "Traceback" not in result.stderr


def test_the_demo_without_opencv_recovers_the_cameras_and_skips_the_pictures(
    run_without_opencv, files
):
    result = run_without_opencv(*WORKS["demo"], cwd=files)
    assert result.returncode == 0, result.stderr
    skipped = [line for line in result.stdout.splitlines() if "pictures skipped" in line]
    assert len(skipped) == 1
    assert HINT in skipped[0]
    assert result.stdout.count("recovered") >= 6
    assert not (files / "demo" / "demo.png").exists()


@pytest.mark.parametrize("name", sorted(NEEDS))
def test_a_command_that_needs_opencv_says_so_in_one_line(run_without_opencv, files, name):
    result = run_without_opencv(*NEEDS[name], cwd=files)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert HINT in lines[0]
    assert lines[0].startswith(f"pfields {NEEDS[name][0]}: ")
    assert "internal error" not in lines[0]
