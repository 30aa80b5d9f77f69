"""``pfields.batch``: the arguments of the file and image batches are checked when called."""

from __future__ import annotations

import math

import pytest

import pfields as pf
from pfields import batch


def test_expand_paths_checks_the_suffixes(tmp_path):
    (tmp_path / "a.NPZ").write_bytes(b"")
    (tmp_path / "b.txt").write_bytes(b"")
    assert batch.expand_paths([tmp_path], suffixes=[".npz"]) == ([tmp_path / "a.NPZ"], {})
    with pytest.raises(pf.InvalidTypeError, match="suffixes must be a sequence"):
        batch.expand_paths([tmp_path], suffixes=math.nan)
    with pytest.raises(pf.InvalidTypeError, match=r"suffixes\[1\] must be a suffix"):
        batch.expand_paths([], suffixes=[".npz", 1])


def test_calibrate_images_checks_its_arguments_before_loading_torch(tmp_path):
    with pytest.raises(pf.InvalidTypeError, match="paths must be a sequence"):
        batch.calibrate_images(math.nan, tmp_path / "net.pth")
    with pytest.raises(pf.InvalidTypeError, match=r"paths\[0\] must be a path"):
        batch.calibrate_images([1], tmp_path / "net.pth")
    with pytest.raises(pf.InvalidTypeError, match="checkpoint must be a path"):
        batch.calibrate_images([], math.nan)
    with pytest.raises(FileNotFoundError, match="No such file or directory"):
        batch.calibrate_images([], tmp_path / "net.pth")
    with pytest.raises(pf.FileFormatError, match="is a folder"):
        batch.calibrate_images([], tmp_path)
    (tmp_path / "net.pth").write_bytes(b"")
    with pytest.raises(pf.InvalidTypeError, match="version must be"):
        batch.calibrate_images([], tmp_path / "net.pth", version=1)
    with pytest.raises(pf.InvalidTypeError, match="fields_dir must be a path"):
        batch.calibrate_images([], tmp_path / "net.pth", fields_dir=math.nan)
