"""Cameras on the command line: every form --camera reads, every form calibrate writes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import pfields as pf
from pfields.cli import main
from pfields.interop import colmap
from pfields.interop.colmap_files import format_camera_line, read_cameras, write_cameras
from pfields.interop.opencv_files import read_opencv_camera, write_opencv_camera

LENS = pf.BrownConrady(64, 48, 50.5, 50.5, 32.25, 23.75, k1=-0.08, k2=0.004, p1=2e-4, p2=-1e-4)


@pytest.fixture
def forms(tmp_path):
    """The same camera (no roll or pitch: COLMAP has none) in every form --camera reads."""
    json_path = tmp_path / "lens.json"
    json_path.write_text(json.dumps(pf.dict_from_camera(LENS)))
    other = pf.Pinhole(64, 48, 40.0, 40.0, 32.0, 24.0)
    write_cameras(tmp_path / "cameras.txt", {1: other, 2: LENS})
    write_cameras(tmp_path / "cameras.bin", {1: other, 2: LENS})
    write_cameras(tmp_path / "one.txt", {5: LENS})
    write_opencv_camera(tmp_path / "calibration.yml", LENS)
    write_opencv_camera(tmp_path / "calibration.json", LENS)
    return {
        "pfields json": [str(json_path)],
        "colmap line": [format_camera_line(2, colmap.camera_to_colmap(LENS))],
        "colmap line without id": [format_camera_line(2, colmap.camera_to_colmap(LENS))[2:]],
        "cameras.txt": [str(tmp_path / "cameras.txt"), "--camera-id", "2"],
        "cameras.bin": [str(tmp_path / "cameras.bin"), "--camera-id", "2"],
        "cameras.txt of one": [str(tmp_path / "one.txt")],
        "opencv yaml": [str(tmp_path / "calibration.yml")],
        "opencv json": [str(tmp_path / "calibration.json")],
    }


FORMS = [
    "pfields json",
    "colmap line",
    "colmap line without id",
    "cameras.txt",
    "cameras.bin",
    "cameras.txt of one",
    "opencv yaml",
    "opencv json",
]


@pytest.mark.parametrize("form", FORMS)
def test_field_reads_every_form_as_the_same_camera(forms, tmp_path, form, capsys):
    out = tmp_path / "field.npz"
    assert main(["field", "--camera", *forms[form], "--out", str(out)]) == 0
    capsys.readouterr()
    assert pf.load_camera(out) == LENS


@pytest.mark.parametrize("form", ["colmap line", "cameras.bin", "opencv yaml"])
def test_reproject_undistorts_with_every_form(forms, tmp_path, form, capsys):
    image = (np.arange(64 * 48 * 3) % 251).astype(np.uint8).reshape(48, 64, 3)
    photo = pf.write_image(tmp_path / "photo.png", image)
    args = ["reproject", str(photo), "--to", "pinhole"]
    assert main([*args, "--camera", *forms["pfields json"], "--out", str(tmp_path / "a.png")]) == 0
    assert main([*args, "--camera", *forms[form], "--out", str(tmp_path / "b.png")]) == 0
    capsys.readouterr()
    np.testing.assert_array_equal(
        pf.read_image(tmp_path / "a.png"), pf.read_image(tmp_path / "b.png")
    )


def test_reproject_to_a_camera_of_a_colmap_file(forms, tmp_path, capsys):
    image = (np.arange(64 * 48 * 3) % 251).astype(np.uint8).reshape(48, 64, 3)
    photo = pf.write_image(tmp_path / "photo.png", image)
    camera = ["--camera", *forms["pfields json"]]
    colmap_file = forms["cameras.bin"][0]
    out_a, out_b = str(tmp_path / "a.png"), str(tmp_path / "b.png")
    pinhole = tmp_path / "pinhole.json"
    pinhole.write_text(json.dumps(pf.dict_from_camera(pf.Pinhole(64, 48, 40.0, 40.0, 32.0, 24.0))))
    assert main(["reproject", str(photo), *camera, "--to", str(pinhole), "--out", out_a]) == 0
    to = ["--to", colmap_file, "--to-camera-id", "1"]
    assert main(["reproject", str(photo), *camera, *to, "--out", out_b]) == 0
    capsys.readouterr()
    np.testing.assert_array_equal(pf.read_image(out_a), pf.read_image(out_b))
    to = ["--to", "upright", "--to-camera-id", "1"]
    assert main(["reproject", str(photo), *camera, *to, "--out", out_b]) == 2
    assert "--to-camera-id chooses a camera of a --to FILE" in capsys.readouterr().err


def test_a_file_of_several_cameras_needs_its_id(forms, capsys):
    assert main(["field", "--camera", forms["cameras.txt"][0], "--out", "x.npz"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "holds 2 cameras: choose one by id (1, 2)" in err


def test_camera_id_only_goes_with_a_colmap_file(forms, capsys):
    assert main(["field", "--camera", *forms["opencv yaml"], "--camera-id", "1"]) == 2
    assert "--camera-id chooses a camera of a COLMAP cameras file" in capsys.readouterr().err
    assert main(["field", "--size", "8x6", "--camera-id", "1"]) == 2
    assert "give --camera" in capsys.readouterr().err


# -- calibrate: choosing what to fit, and writing the cameras -------------------------------


@pytest.fixture
def pinhole_field(tmp_path):
    camera = pf.Pinhole.from_degrees(48, 36, vfov_deg=64, roll_deg=6, pitch_deg=-9, cx=25.0)
    return str(pf.save_field(tmp_path / "p.npz", pf.perspective_field(camera))), camera


def fitted_camera(path, capsys, *extra):
    assert main(["calibrate", path, "--json", "--max-pixels", "300", *extra]) == 0
    report = json.loads(capsys.readouterr().out)
    return pf.camera_from_dict(report["camera"]), report


def test_colmap_output_is_a_cameras_txt_pycolmap_reads(pinhole_field, tmp_path, capsys):
    pycolmap = pytest.importorskip("pycolmap")
    path, _ = pinhole_field
    fitted, _ = fitted_camera(path, capsys)
    assert main(["calibrate", path, "--max-pixels", "300", "--camera-format", "colmap"]) == 0
    text = capsys.readouterr().out
    assert f"# {path}: roll {fitted.roll!r}" in text  # what a COLMAP camera does not hold
    (tmp_path / "cameras.txt").write_text(text)
    for name in ("images", "points3D"):
        (tmp_path / f"{name}.txt").write_text("")
    rec = pycolmap.Reconstruction()
    rec.read_text(str(tmp_path))
    camera = colmap.camera_from_colmap(rec.cameras[1])
    assert camera == fitted.replace(roll=0.0, pitch=0.0)  # exactly


def test_opencv_output_is_a_file_cv2_reads(pinhole_field, tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    path, _ = pinhole_field
    fitted, _ = fitted_camera(path, capsys)
    assert main(["calibrate", path, "--max-pixels", "300", "--camera-format", "opencv"]) == 0
    (tmp_path / "c.yml").write_text(capsys.readouterr().out)
    fs = cv2.FileStorage(str(tmp_path / "c.yml"), cv2.FILE_STORAGE_READ)
    k = fs.getNode("camera_matrix").mat()
    fs.release()
    np.testing.assert_array_equal(k, pf.interop.opencv.matrix_from_camera(fitted))
    assert read_opencv_camera(tmp_path / "c.yml") == fitted  # with roll and pitch


def test_json_output_and_camera_files(pinhole_field, tmp_path, capsys):
    path, _ = pinhole_field
    fitted, _ = fitted_camera(path, capsys)
    assert main(["calibrate", path, "--max-pixels", "300", "--camera-format", "json"]) == 0
    assert pf.camera_from_dict(json.loads(capsys.readouterr().out)) == fitted
    for name, read in [
        ("cameras.bin", lambda p: colmap.camera_from_colmap(*read_cameras(p)[1])),
        ("cameras.txt", lambda p: colmap.camera_from_colmap(*read_cameras(p)[1])),
        ("c.yaml", read_opencv_camera),
        ("c.json", pf.interop.load_any_camera),
    ]:
        out = tmp_path / name
        assert main(["calibrate", path, "--max-pixels", "300", "--camera-out", str(out)]) == 0
        assert f"wrote {out}" in capsys.readouterr().err
        expected = fitted.replace(roll=0.0, pitch=0.0) if "cameras" in name else fitted
        assert read(out) == expected, name


def test_several_cameras_go_to_colmap_with_ids_in_order(tmp_path, capsys):
    cams = [pf.Pinhole.from_degrees(40, 30, vfov_deg=v, pitch_deg=5) for v in (50, 70)]
    paths = [
        str(pf.save_field(tmp_path / f"{i}.npz", pf.perspective_field(c)))
        for i, c in enumerate(cams)
    ]
    out = tmp_path / "cameras.txt"
    assert (
        main(["calibrate", *paths, "--max-pixels", "300", "--camera-out", str(out), "--quiet"]) == 0
    )
    capsys.readouterr()
    read = read_cameras(out)
    assert list(read) == [1, 2]
    for camera_id, cam in zip(read, cams, strict=True):
        fitted = colmap.camera_from_colmap(*read[camera_id])
        assert math.isclose(fitted.fy, cam.fy, rel_tol=1e-6)
    assert main(["calibrate", *paths, "--camera-out", str(tmp_path / "c.json"), "--quiet"]) == 2
    assert "holds one camera; got 2" in capsys.readouterr().err


def test_estimate_chooses_the_fitted_parameters(tmp_path, capsys):
    field = pf.perspective_field(LENS.replace(roll=0.1, pitch=0.05))
    path = str(pf.save_field(tmp_path / "lens.npz", field))
    model = ["--model", pf.BrownConrady.model]
    _, held = fitted_camera(path, capsys, *model, "--estimate", "k1,k2")
    assert {"p1", "p2"} <= set(held["fixed"])
    fitted, chosen = fitted_camera(path, capsys, *model)  # the default set: OPENCV's
    assert not {"k1", "k2", "p1", "p2"} & set(chosen["fixed"])
    # the exact field of a lens with tangential terms: they are recovered
    assert abs(fitted.p1 - LENS.p1) < 1e-6
    assert abs(fitted.p2 - LENS.p2) < 1e-6
    assert main(["calibrate", path, *model, "--estimate", "nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_a_prior_pulls_the_fit(tmp_path, capsys):
    # a noisy field (a prior's weight is the fit's own uncertainty: an exact field has none)
    camera = pf.Pinhole.from_degrees(48, 36, vfov_deg=64, roll_deg=6, pitch_deg=-9)
    noisy = pf.perturb_field(pf.perspective_field(camera), 0, noise_deg=3.0)
    path = str(pf.save_field(tmp_path / "noisy.npz", noisy))
    _, free = fitted_camera(path, capsys)
    priors = ["--prior", "vfov_deg=80:0.01", "--prior", "roll_deg=6:1"]
    _, pulled = fitted_camera(path, capsys, *priors)
    # a prior of 0.01° at 80°: the fit moves most of the way from where the field puts it
    start = free["values"]["vfov_deg"]
    assert abs(start - 64) < 8  # what the noisy field says
    assert pulled["values"]["vfov_deg"] - start > 0.8 * (80 - start)


@pytest.mark.parametrize(
    ("prior", "message"),
    [
        ("vfov_deg=70", "NAME=MEAN:SIGMA"),
        ("vfov_deg=70:0", "SIGMA > 0"),
        ("vfov=1.2:0.1", "vfov_deg=MEAN:SIGMA in degrees"),
    ],
)
def test_bad_priors_are_usage_errors(pinhole_field, capsys, prior, message):
    path, _ = pinhole_field
    with pytest.raises(SystemExit) as info:
        main(["calibrate", path, "--prior", prior])
    assert info.value.code == 2
    assert message in capsys.readouterr().err
