"""Long work prints a line on stderr per stage (issue 26: a 16384² field or reprojection ran
for more than 15 s without a word). The threshold is lowered here so small work counts."""

from __future__ import annotations

import io
import json
import re

import pytest

import pfields as pf
import pfields.cli._common as common
from pfields.cli import main

STAGE = re.compile(r"^pfields (\w+): (.+?)(?: …|: \d+\.\d s)$")


def _stages(err: str) -> list[tuple[str, str, bool]]:
    """``(command, stage, finished)`` of every line; every line must be a stage line."""
    out = []
    for line in err.splitlines():
        match = STAGE.match(line)
        assert match, f"not a stage line: {line!r}"
        out.append((match[1], match[2], not line.endswith("…")))
    return out


def _balanced(stages: list[tuple[str, str, bool]]) -> list[str]:
    """Each stage starts, then ends (in order): the names of the stages."""
    assert len(stages) % 2 == 0, stages
    names = []
    for start, end in zip(stages[::2], stages[1::2], strict=True):
        assert start[:2] == end[:2], (start, end)
        assert (start[2], end[2]) == (False, True), (start, end)
        names.append(start[1])
    return names


@pytest.fixture
def long_work(monkeypatch):
    monkeypatch.setattr(common, "LONG_WORK_PIXELS", 1)


def test_field_prints_each_stage_of_long_work(tmp_path, capsys, long_work):
    out, picture = tmp_path / "f.npz", tmp_path / "f.png"
    argv = ["field", "--size", "40x30", "--vfov-deg", "70", "--out", str(out)]
    assert main([*argv, "--picture", str(picture)]) == 0
    captured = capsys.readouterr()
    names = _balanced(_stages(captured.err))
    assert names == [  # every output is made before the first is written
        "computing the field (40×30)",
        "drawing the picture",
        f"writing {out}",
        f"writing {picture}",
    ]
    assert "pfields field:" not in captured.out  # results stay on stdout, progress on stderr


def test_reproject_and_render_print_each_stage(tmp_path, capsys, long_work, panorama_file):
    camera = pf.Pinhole.from_degrees(32, 24, vfov_deg=60)
    assert (
        main(
            [
                "render",
                str(panorama_file),
                "--size",
                "32x24",
                "--vfov-deg",
                "60",
                "--out",
                str(tmp_path / "v.png"),
                "--field",
                str(tmp_path / "v.npz"),
            ]
        )
        == 0
    )
    names = _balanced(_stages(capsys.readouterr().err))
    assert names == [  # every output is made before the first is written
        "rendering the view (32×24)",
        "computing the field",
        f"writing {tmp_path / 'v.png'}",
        f"writing {tmp_path / 'v.npz'}",
    ]
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(pf.dict_from_camera(camera)))
    argv = ["reproject", str(tmp_path / "v.png"), "--camera", str(path), "--to", "upright"]
    assert main([*argv, "--out", str(tmp_path / "u.png")]) == 0
    names = _balanced(_stages(capsys.readouterr().err))
    assert names == [
        "building the maps (32×24)",
        "resampling the image",
        f"writing {tmp_path / 'u.png'}",
    ]


def test_small_work_is_silent(tmp_path, capsys):
    assert common.LONG_WORK_PIXELS == 2048 * 2048
    argv = ["field", "--size", "40x30", "--vfov-deg", "70", "--out", str(tmp_path / "f.npz")]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""


def test_a_failed_stage_prints_no_duration():
    stream = io.StringIO()
    stage = common.Stages("field", 1 << 30, stream=stream)
    with pytest.raises(ZeroDivisionError), stage("computing"):
        1 / 0  # noqa: B018
    assert stream.getvalue() == "pfields field: computing …\n"
