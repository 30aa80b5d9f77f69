"""The commands' files (issue 26): outputs checked before any work, inputs never overwritten,
a file judged by its content, never half the outputs of a failed command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main


@pytest.fixture
def photo(tmp_path, camera) -> Path:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (camera.height, camera.width, 3), dtype=np.uint8)
    return pf.write_image(tmp_path / "photo.png", image)


@pytest.fixture
def camera_json(tmp_path, camera) -> Path:
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(pf.dict_from_camera(camera)))
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def refused(argv, capsys, folder: Path, message: str) -> None:
    before = snapshot(folder)
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert "internal error" not in err
    assert snapshot(folder) == before  # nothing written, nothing overwritten


def test_reproject_never_writes_over_its_input(tmp_path, photo, camera_json, field_file, capsys):
    base = ["reproject", photo, "--camera", camera_json, "--to", "upright"]
    refused([*base, "--out", photo], capsys, tmp_path, "--out")
    refused([*base, "--out", tmp_path / "x.png", "--mask", photo], capsys, tmp_path, "--mask")
    from_field = ["reproject", photo, "--camera", field_file, "--to", "upright"]
    refused(
        [*from_field, "--out", tmp_path / "x.png", "--field", field_file],
        capsys,
        tmp_path,
        "is the same file as CAMERA",
    )
    stem = str(field_file)[: -len(".npz")]  # --field x writes x.npz
    refused(
        [*from_field, "--out", tmp_path / "x.png", "--field", stem],
        capsys,
        tmp_path,
        "is the same file as CAMERA",
    )
    refused(
        [*base, "--out", tmp_path / "x.png", "--mask", tmp_path / "x.png"],
        capsys,
        tmp_path,
        "is the same file as --out",
    )
    link = tmp_path / "link.png"
    link.symlink_to(photo)  # another name of the input
    refused([*base, "--out", link], capsys, tmp_path, "is the same file as IMAGE")
    (tmp_path / "sub").mkdir()
    refused(
        [*base, "--out", tmp_path / "sub" / ".." / "photo.png"],
        capsys,
        tmp_path,
        "is the same file as IMAGE",
    )


def test_a_bad_mask_or_field_output_is_refused_before_out_is_written(
    tmp_path, photo, camera_json, capsys
):
    base = ["reproject", photo, "--camera", camera_json, "--to", "upright", "--out"]
    out = tmp_path / "view.png"
    refused(
        [*base, out, "--mask", tmp_path / "no" / "mask.png"],
        capsys,
        tmp_path,
        "does not exist (nothing was written)",
    )
    refused([*base, out, "--mask", tmp_path / "mask.exr"], capsys, tmp_path, "a .exr image holds")
    refused([*base, out, "--field", tmp_path / "no" / "f.npz"], capsys, tmp_path, "does not exist")
    (tmp_path / "folder.png").mkdir()
    refused([*base, out, "--mask", tmp_path / "folder.png"], capsys, tmp_path, "is a folder")
    assert main([str(a) for a in [*base, out, "--mask", tmp_path / "m.png"]]) == 0
    assert out.exists()


def test_render_checks_both_outputs_before_writing_the_image(tmp_path, panorama_file, capsys):
    base = ["render", panorama_file, "--size", "24x16", "--vfov-deg", "60", "--out"]
    refused(
        [*base, tmp_path / "v.png", "--field", tmp_path / "missing" / "v.npz"],
        capsys,
        tmp_path,
        "missing does not exist (nothing was written)",
    )
    refused([*base, panorama_file], capsys, tmp_path, "is the same file as PANORAMA")
    (tmp_path / "v.npz").mkdir()  # --field v is written as v.npz: a folder
    refused([*base, tmp_path / "v.png", "--field", tmp_path / "v"], capsys, tmp_path, "is a folder")


def test_field_checks_both_outputs_first(tmp_path, capsys):
    refused(
        ["field", "--out", tmp_path / "f.npz", "--picture", tmp_path / "no" / "p.png"],
        capsys,
        tmp_path,
        "does not exist",
    )
    refused(
        ["field", "--out", tmp_path / "f.npz", "--picture", tmp_path / "f.npz"],
        capsys,
        tmp_path,
        "cannot write images with suffix '.npz'",
    )
    refused(
        ["field", "--out", tmp_path / "same.png", "--picture", tmp_path / "same.png.npz"],
        capsys,
        tmp_path,
        "cannot write images",
    )


def test_inputs_are_judged_by_content(tmp_path, photo, field_file, capsys):
    out = tmp_path / "overlay.png"
    refused(
        ["draw", field_file, photo, "--out", out],
        capsys,
        tmp_path,
        f"IMAGE {field_file} holds a field file (a zip archive or pickle), not an image",
    )
    disguised = tmp_path / "field_named.png"
    disguised.write_bytes(Path(field_file).read_bytes())
    refused(
        ["draw", photo, photo, "--out", out],
        capsys,
        tmp_path,
        f"FIELD {photo} holds an image, not a field file",
    )
    # by content, whatever the suffix: a PNG named .npz is an image, a field named .png a field
    renamed = tmp_path / "photo.npz"
    renamed.write_bytes(photo.read_bytes())
    assert main(["draw", str(renamed), str(field_file), "--out", str(out)]) == 0
    refused(
        ["calibrate", disguised],
        capsys,
        tmp_path,
        "holds a field file (a zip archive or pickle) but is named like an image (.png)",
    )
    refused(["calibrate", renamed], capsys, tmp_path, "an image, not a field file")


def test_evaluate_reads_upper_case_suffixes_and_names_folders(tmp_path, camera, capsys):
    pred, gt = tmp_path / "pred", tmp_path / "gt"
    pred.mkdir()
    gt.mkdir()
    field = pf.perspective_field(camera)
    for folder in (pred, gt):
        pf.save_field(folder / "a.NPZ", field)
        pf.save_field(folder / "b.npz", field)
    (pred / "c.npz").mkdir()
    pf.save_field(gt / "c.npz", field)
    assert main(["evaluate", str(pred), str(gt), "--json"]) == 1
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert sorted(result["images"]) == ["a.NPZ", "b.npz"]
    assert result["failed"] == {"c.npz": f"{pred / 'c.npz'} is a folder, not a field file"}
    assert "c.npz: " in captured.err
