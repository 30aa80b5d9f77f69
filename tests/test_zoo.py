"""docs/zoo.py keeps one picture per registered camera model (no image is made here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pfields as pf
from pfields.cameras import MODELS

DOCS = Path(__file__).resolve().parents[1] / "docs"


def load_zoo():
    spec = importlib.util.spec_from_file_location("zoo", DOCS / "zoo.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_zoo_lists_every_registered_model_in_order():
    zoo = load_zoo()
    assert list(zoo.ZOO) == list(MODELS)


def test_every_zoo_camera_is_of_its_model():
    for model, (caption, make) in load_zoo().ZOO.items():
        camera = make()
        assert isinstance(camera, MODELS[model]), model
        assert camera.model == model
        assert caption


def test_the_gallery_shows_every_zoo_picture_and_it_exists():
    zoo = load_zoo()
    text = (DOCS / "gallery.md").read_text(encoding="utf-8")
    for model in MODELS:
        name = zoo.picture_name(model)
        assert f"(gallery/{name})" in text, name
        assert (DOCS / "gallery" / name).is_file(), f"run python docs/zoo.py: {name} missing"
    assert "(gallery/zoo.png)" in text
    stale = {p.name for p in (DOCS / "gallery").glob("zoo_*.png")} - {
        zoo.picture_name(m) for m in MODELS
    }
    assert not stale, f"pictures of models no longer registered: {sorted(stale)}"


def test_the_readme_shows_the_zoo():
    readme = (DOCS.parent / "README.md").read_text(encoding="utf-8")
    assert "(docs/gallery/zoo.png)" in readme
    for cls in (pf.BrownConrady, pf.KannalaBrandt, pf.DoubleSphere, pf.EnhancedUnified):
        assert cls.__name__ in readme
