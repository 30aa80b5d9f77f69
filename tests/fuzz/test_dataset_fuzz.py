"""Dataset folders under attack (issue 26): manifest mutations, swapped and truncated files,
symlinks. Reading a tampered dataset either serves views whose image, field and camera agree,
or raises a pfields error (``OSError`` for a file that is gone) — never another exception,
never a file from outside the dataset's folder."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from profiles import fuzz

import pfields as pf
from pfields import dataset as ds

SIZE = (12, 8)  # width, height of the views
#: The pixel value of the image outside the dataset: a view never shows it.
SENTINEL = 77


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("dataset-fuzz")
    src = root / "src"
    src.mkdir()
    pf.write_image(src / "room.png", pf.synthetic_panorama(64, 32, seed=0))
    config = ds.DatasetConfig(views_per_panorama=3, width=SIZE[0], height=SIZE[1])
    ds.generate(config, src, root / "set", progress=False)
    outside = root / "outside"
    outside.mkdir()
    pf.write_image(outside / "x.png", np.full((SIZE[1], SIZE[0], 3), SENTINEL, np.uint8))
    camera = pf.Pinhole.from_fov(*SIZE, 0.5, roll=0.777)
    pf.save_field(outside / "x.npz", pf.perspective_field(camera), camera=camera)
    return root


FILES = [
    f"{kind}/room_{i:04d}.{ext}"
    for kind, ext in (("images", "png"), ("fields", "npz"))
    for i in range(3)
]
HOSTILE_VALUES = [
    "../outside/x.png",
    "../outside/x.npz",
    "images/../../outside/x.png",
    "/etc/hostname",
    "file:///etc/hostname",
    "memory://x.png",
    "c:x.png",
    "images//room_0000.png",
    "images\\room_0000.png",
    "",
    "images/room_0001.png",
    "fields/room_0002.npz",
    "images",
    0,
    -1.5,
    True,
    None,
    [],
    {"model": "pinhole"},
    "x" * 5000,
]
KEYS = ["image", "field", "camera", "name", "yaw", "width", "height", "view"]

attack = st.tuples(
    st.just("set"),
    st.integers(0, 2),
    st.sampled_from(["image", "field"]),
    st.sampled_from(HOSTILE_VALUES),
)
mutation = st.one_of(
    attack,
    st.tuples(
        st.just("set"), st.integers(0, 2), st.sampled_from(KEYS), st.sampled_from(HOSTILE_VALUES)
    ),
    st.tuples(
        st.just("camera"),
        st.integers(0, 2),
        st.sampled_from(["fx", "width", "model", "roll"]),
        st.sampled_from([0, -1.0, 1e300, "pinhole", "warped", None, 24, 6]),
    ),
    st.tuples(st.just("bytes"), st.integers(0, 10_000), st.sampled_from(["flip", "cut", "nest"])),
    st.tuples(st.just("swap"), st.sampled_from(FILES), st.sampled_from(FILES)),
    st.tuples(st.just("truncate"), st.sampled_from(FILES), st.floats(0, 1)),
    st.tuples(
        st.just("link"),
        st.sampled_from(FILES),
        st.sampled_from(
            [
                "../../outside/x.png",
                "../../outside/x.npz",
                "../../outside",
                "nowhere",
                "room_0001.png",
                "../images/room_0000.png",
            ]
        ),
    ),
    st.tuples(st.just("delete"), st.sampled_from([*FILES, "dataset.json"])),
)


def apply(root: Path, change: tuple) -> None:
    manifest = root / ds.MANIFEST
    kind = change[0]
    if kind in ("set", "camera"):
        try:
            lines = manifest.read_text().splitlines()
            record = json.loads(lines[change[1]])
            record["camera"].get("model")
        except (
            OSError,
            ValueError,
            RecursionError,
            IndexError,
            TypeError,
            AttributeError,
            KeyError,
        ):
            return  # an earlier change broke the line: nothing to edit
        if kind == "set":
            record[change[2]] = change[3]
        else:
            record["camera"][change[2]] = change[3]
        lines[change[1]] = json.dumps(record)
        manifest.write_text("\n".join(lines) + "\n")
    elif kind == "bytes":
        data = bytearray(manifest.read_bytes())
        at = change[1] % max(len(data), 1)
        if change[2] == "flip" and data:
            data[at] ^= 0x20
        elif change[2] == "cut":
            del data[at:]
        else:
            data[at:at] = b"[" * 50_000
        manifest.write_bytes(bytes(data))
    elif kind == "swap":
        a, b = root / change[1], root / change[2]
        if a.is_file() and b.is_file():
            da, db = a.read_bytes(), b.read_bytes()
            a.write_bytes(db)
            b.write_bytes(da)
    elif kind == "truncate":
        path = root / change[1]
        if path.is_file() and not path.is_symlink():
            data = path.read_bytes()
            path.write_bytes(data[: int(len(data) * change[2])])
    elif kind == "link":
        path = root / change[1]
        if path.is_symlink() or path.exists():
            path.unlink()
        os.symlink(change[2], path)
    elif kind == "delete":
        path = root / change[1]
        if path.is_symlink() or path.is_file():
            path.unlink()


def read_everything(root: Path) -> int:
    """Every view's camera, image and field; returns how many were served."""
    try:
        views = ds.open(root)
    except (pf.PFieldsError, OSError):
        return 0
    served = 0
    for i in range(len(views)):
        try:
            view = views[i]
        except pf.PFieldsError:
            continue
        for what in ("image", "field"):
            try:
                value = getattr(view, what)
            except (pf.PFieldsError, OSError):
                continue
            shape = value.shape[:2] if what == "image" else value.shape
            assert shape == (view.camera.height, view.camera.width)
            if what == "image":
                assert not np.all(value == SENTINEL), "an image from outside the dataset"
            else:
                served += 1
    return served


@fuzz(ci=40, deep=2000)
@given(first=st.one_of(attack, mutation), changes=st.lists(mutation, max_size=3))
def test_tampered_datasets_are_read_safely_or_refused(base, tmp_path_factory, first, changes):
    root = Path(tmp_path_factory.mktemp("tampered", numbered=True)) / "set"
    shutil.copytree(base / "set", root, symlinks=True)
    for change in [first, *changes]:
        apply(root, change)
    read_everything(root)
    shutil.rmtree(root.parent)


def test_the_untouched_dataset_is_served_whole(base):
    assert read_everything(base / "set") == 3
