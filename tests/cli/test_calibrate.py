import csv
import io
import json

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main

from .conftest import official_npz


@pytest.fixture
def folder(tmp_path, camera):
    """Three field files in three layouts, and one that is not a field."""
    field = pf.perspective_field(camera)
    folder = tmp_path / "fields"
    folder.mkdir()
    pf.save_field(folder / "a.npz", field, camera=camera)
    np.savez(folder / "b.npz", up=field.up, latitude=field.latitude)
    official_npz(folder / "c.npz", field)
    (folder / "d.npz").write_bytes(b"junk")
    (folder / "notes.txt").write_text("not a field file suffix: ignored")
    return folder


def check_camera(values, camera, tol=1e-5):
    assert abs(values["roll_deg"] - np.degrees(camera.roll)) < tol
    assert abs(values["pitch_deg"] - np.degrees(camera.pitch)) < tol
    assert abs(values["cx"] - camera.cx) < 1e-3


def test_one_file_prints_values_with_standard_errors(field_file, capsys):
    assert main(["calibrate", str(field_file)]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"{field_file}: pinhole fit ok")
    assert "roll_deg" in text
    assert "-7.000000 ±" in text


def test_a_folder_gives_a_table_streamed_in_order(folder, camera, capsys):
    assert main(["calibrate", str(folder), "--quiet"]) == 1  # d.npz is not a field
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert lines[0].split() == ["status", "roll°", "pitch°", "vfov°", "focal", "cx", "cy", "file"]
    assert [line.split()[-1].rsplit("/", 1)[-1] for line in lines[1:]] == [
        "a.npz",
        "b.npz",
        "c.npz",
        "d.npz",
    ]
    assert [line.split()[0] for line in lines[1:]] == ["ok", "ok", "ok", "error"]
    assert lines[1].split()[1:3] == ["-7.0000", "11.0000"]
    assert captured.err.count("\n") == 1
    assert captured.err.startswith("pfields calibrate: error: ")
    assert "d.npz: not a readable .npz field file" in captured.err


def test_json_lines_and_csv(folder, camera, capsys):
    files = [str(folder / n) for n in ("a.npz", "b.npz", "c.npz")]
    assert main(["calibrate", *files, "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["file"] for r in records] == files
    for r in records:
        check_camera(r["values"], camera, tol=1e-4 if r["file"].endswith("c.npz") else 1e-6)
    assert main(["calibrate", str(folder / "*.npz"), "--csv", "--separate-focals"]) == 1
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["file"].rsplit("/", 1)[-1] for r in rows] == ["a.npz", "b.npz", "c.npz", "d.npz"]
    assert rows[0]["success"] == "True"
    assert abs(float(rows[0]["fx"]) - camera.fx) < 1e-4
    assert rows[3]["success"] == ""
    assert "not a readable" in rows[3]["message"]


def test_a_json_error_record(folder, capsys):
    assert main(["calibrate", str(folder / "d.npz"), "--json"]) == 2  # nothing could be read
    record = json.loads(capsys.readouterr().out)
    assert record["file"].endswith("d.npz")
    assert "not a readable" in record["error"]


def test_nothing_to_read(tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "missing.npz")]) == 2
    assert "missing.npz: No such file or directory" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "*.npz")]) == 2
    assert "no file matches this pattern" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path)]) == 2
    assert "no field files" in capsys.readouterr().err


def test_bad_options(field_file, capsys):
    assert main(["calibrate", str(field_file), "--workers", "-1"]) == 2
    assert "--workers must be ≥ 0" in capsys.readouterr().err
    assert main(["calibrate", str(field_file), "--max-pixels", "-3"]) == 2


@pytest.mark.slow
def test_workers_give_the_same_results_in_the_same_order(folder, capsys):
    files = [str(folder / n) for n in ("a.npz", "b.npz", "c.npz", "d.npz")] * 2
    assert main(["calibrate", *files, "--json"]) == 1
    one = capsys.readouterr().out
    assert main(["calibrate", *files, "--json", "--workers", "2"]) == 1
    two = capsys.readouterr().out
    strip = [
        {k: v for k, v in json.loads(line).items() if k != "elapsed_ms"}
        for line in one.splitlines()
    ]
    again = [
        {k: v for k, v in json.loads(line).items() if k != "elapsed_ms"}
        for line in two.splitlines()
    ]
    assert strip == again
