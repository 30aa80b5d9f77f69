"""One run of each command in a subprocess, as a person runs them; and the signals."""

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

import pfields as pf


def pfields_cmd(*args, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "pfields", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        **kwargs,
    )


def ok(result):
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    return result.stdout


@pytest.mark.slow
def test_field_render_draw_calibrate_evaluate(tmp_path, panorama_file):
    view, field = tmp_path / "view.png", tmp_path / "view.npz"
    ok(
        pfields_cmd(
            "field", "--size", "48x32", "--out", tmp_path / "f.npz", "--picture", tmp_path / "f.png"
        )
    )
    ok(
        pfields_cmd(
            "render",
            panorama_file,
            "--out",
            view,
            "--field",
            field,
            "--size",
            "48x32",
            "--pitch-deg",
            "9",
        )
    )
    ok(pfields_cmd("draw", view, field, "--out", tmp_path / "overlay.png"))
    out = ok(pfields_cmd("calibrate", field, "--json"))
    assert abs(json.loads(out)["values"]["pitch_deg"] - 9) < 1e-6
    out = ok(pfields_cmd("evaluate", field, field, "--json"))
    assert json.loads(out)["summary"]["up_mean_deg"] == 0


@pytest.mark.slow
def test_dataset_and_demo(tmp_path, panorama_file):
    ok(
        pfields_cmd(
            "dataset",
            panorama_file.parent,
            tmp_path / "out",
            "--views-per-panorama",
            "1",
            "--size",
            "32x32",
            "--quiet",
        )
    )
    assert len(list((tmp_path / "out" / "fields").glob("*.npz"))) == 1
    ok(pfields_cmd("demo", "--out", tmp_path / "demo", "--size", "64x48"))


def test_errors_are_one_line(tmp_path):
    result = pfields_cmd("render", tmp_path / "none.jpg", "--out", tmp_path / "v.png")
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert result.stderr.startswith("pfields render: error: ")


def many_fields(folder, count):
    folder.mkdir()
    camera = pf.Pinhole.from_degrees(160, 120, vfov_deg=60, roll_deg=3, pitch_deg=5)
    path = pf.save_field(folder / "f000.npz", pf.perspective_field(camera))
    data = path.read_bytes()
    for k in range(1, count):
        (folder / f"f{k:03d}.npz").write_bytes(data)
    return folder


def test_a_closed_pipe_ends_quietly(tmp_path):
    folder = many_fields(tmp_path / "fields", 30)
    process = subprocess.Popen(
        [sys.executable, "-m", "pfields", "calibrate", folder, "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    first = process.stdout.readline()
    process.stdout.close()  # as `| head -n 1` does
    _, err = process.communicate(timeout=60)
    assert json.loads(first)["success"] is True
    assert process.returncode == 141
    assert err == b""


def processes_with(marker):
    """Ids of the live processes whose environment holds ``marker``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if marker.encode() in (entry / "environ").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found


def wait_until_gone(marker, seconds=10.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not processes_with(marker):
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_or_killed_runs_leave_no_workers(tmp_path, how):
    folder = many_fields(tmp_path / "fields", 60)
    marker = f"PFIELDS_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, marker.split("=")[0]: marker.split("=")[1]}
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pfields",
            "calibrate",
            folder,
            "--workers",
            "2",
            "--max-pixels",
            "0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    assert process.stdout.readline()  # the workers are running
    assert len(processes_with(marker)) >= 3  # the parent and its two workers
    process.send_signal(how)
    _, err = process.communicate(timeout=60)
    if how == signal.SIGINT:
        assert process.returncode == 130
        assert err.decode().strip() == "pfields calibrate: interrupted"
    assert wait_until_gone(marker), processes_with(marker)
