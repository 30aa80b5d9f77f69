"""``evaluate_paths`` inputs (issue 26): float masks holding NaN, field files by suffix in any
case, entries named like field files that are not files. No file is ever skipped in silence."""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf
from pfields.evaluation import evaluate_paths

GT = pf.Pinhole.from_degrees(12, 8, vfov_deg=60, roll_deg=5, pitch_deg=10)
PRED = pf.Pinhole.from_degrees(12, 8, vfov_deg=55, roll_deg=2, pitch_deg=14)


@pytest.fixture
def folders(tmp_path):
    gt, pred, masks = tmp_path / "gt", tmp_path / "pred", tmp_path / "masks"
    for folder in (gt, pred, masks):
        folder.mkdir()
    for name in ("a.npz", "b.NPZ", "c.Npz"):  # save_field writes .npz: renamed after
        for folder, camera in ((gt, GT), (pred, PRED)):
            pf.save_field(folder / "tmp.npz", pf.perspective_field(camera)).rename(folder / name)
    return pred, gt, masks


def test_field_files_are_found_whatever_the_suffix_case(folders):
    pred, gt, _ = folders
    result = evaluate_paths(pred, gt)
    assert sorted(result.errors) == ["a.npz", "b.NPZ", "c.Npz"]
    assert result.failures == {}
    reference = pf.field_errors(pf.perspective_field(PRED), pf.perspective_field(GT))
    for errors in result.errors.values():
        assert errors.as_dict() == reference.as_dict()


@pytest.mark.parametrize("where", ["pred", "gt", "both"])
def test_a_folder_named_like_a_field_file_is_reported(folders, where):
    pred, gt, _ = folders
    for folder in {"pred": [pred], "gt": [gt], "both": [pred, gt]}[where]:
        (folder / "d.npz").mkdir()
    result = evaluate_paths(pred, gt)
    assert sorted(result.errors) == ["a.npz", "b.NPZ", "c.Npz"]
    assert list(result.failures) == ["d.npz"]
    assert "is a folder, not a field file" in result.failures["d.npz"]


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_a_float_mask_holding_non_finite_values_is_refused(folders, bad, dtype):
    pred, gt, masks = folders
    mask = np.ones((8, 12), dtype)
    mask[2, 3] = bad
    for stem in ("a", "b", "c"):
        np.save(masks / f"{stem}.npy", mask)
    result = evaluate_paths(pred, gt, mask_dir=masks)
    assert result.errors == {}
    assert sorted(result.failures) == ["a.npz", "b.NPZ", "c.Npz"]
    assert all("NaN or infinite" in reason for reason in result.failures.values())


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.uint8, np.bool_])
def test_a_finite_mask_selects_its_non_zero_pixels(folders, dtype):
    pred, gt, masks = folders
    inside = np.zeros((8, 12), bool)
    inside[1:6, 2:9] = True
    value = 0.5 if np.dtype(dtype).kind == "f" else 3  # any non-zero number is inside
    np.save(masks / "a.npy", np.where(inside, value, 0).astype(dtype))
    np.save(masks / "b.npy", inside)
    np.save(masks / "c.npy", inside)
    result = evaluate_paths(pred, gt, mask_dir=masks)
    reference = pf.field_errors(pf.perspective_field(PRED), pf.perspective_field(GT), mask=inside)
    assert result.errors["a.npz"].as_dict() == reference.as_dict()
