"""Datasets draw only cameras that exist, for every model ``pfields dataset`` offers (issue 26)."""

from __future__ import annotations

import hashlib
import json
import math
import re

import numpy as np
import pytest

import pfields as pf
from pfields.cameras import dict_from_camera, model_class
from pfields.cli import main
from pfields.panorama import samplable_models
from pfields.panorama.samplers import FOLD_MARGIN

#: ``sample_cameras(64, 7, model=m, width=48, height=32)`` before the fold bound (pfields
#: 0.x main, 2026-12): the models that never drew a camera beyond their lens keep it. The
#: array-API kernels (issue 23) moved the focal lengths of three models by rounding
#: (Kannala–Brandt and EUCM ≤ 2.5e-16 relative, division ≤ 1.6e-12): their digests are
#: those of the same draws on the rewritten kernels. Issue 24's faster kernels moved two
#: of the 64 rad-tan thin-prism focal lengths by 2.2e-16 relative (one ulp). Issue 25's
#: round 4 narrowed the prism fisheyes' typical ``s2, s4`` (±1e-3 → ±2e-4, the r⁴ prism
#: terms COLMAP's lenses do not have), which the sampler draws from: both models' digests
#: are the new draws (neither model was in a release before).
UNCHANGED = {
    "pinhole": "718c8ed6a2ba9d10",
    "unified": "4db3cd53e3504391",
    "equirectangular": "93239ea0b117dd0e",
    "kannala_brandt": "2d5d17125804a296",
    "thin_prism_fisheye": "5e5acec8fd09d07c",
    "rad_tan_thin_prism_fisheye": "1081d830869af15a",
    "fov": "f8feba61318b19a4",
    "eucm": "f08e1c1c1d1ec686",
    "double_sphere": "845c696ca5663842",
    "division": "e488dbdf31af8629",  # none of these 64 drew beyond its lens
}


@pytest.mark.parametrize("model", sorted(UNCHANGED))
def test_models_that_always_worked_draw_the_same_cameras(model):
    cams = pf.sample_cameras(64, 7, model=model, width=48, height=32)
    text = json.dumps([dict_from_camera(c) for c in cams])
    assert hashlib.sha256(text.encode()).hexdigest()[:16] == UNCHANGED[model]


def _spy(monkeypatch, model, *, build=True):
    """Record the vfov each camera is built from (``cls.sample`` is the model's hook)."""
    cls = model_class(model)
    drawn: list[tuple[float, dict[str, float]]] = []
    real = cls.sample.__func__

    def sample(klass, width, height, *, vfov, **rest):
        lens = {p.name: rest[p.name] for p in klass.parameters}
        drawn.append((vfov, lens))
        return real(klass, width, height, vfov=vfov, **rest) if build else None

    monkeypatch.setattr(cls, "sample", classmethod(sample))
    return cls, drawn


@pytest.mark.parametrize("model", samplable_models())
def test_every_model_draws_only_cameras_its_lens_can_see(monkeypatch, model):
    cls, drawn = _spy(monkeypatch, model)
    cams = pf.sample_cameras(60, 3, model=model, width=40, height=30)
    assert len(cams) == 60
    low, high = pf.panorama.PRESETS["training"]["vfov_range"]
    for vfov, lens in drawn:
        limit = cls.max_vfov(lens)
        assert low <= vfov <= (high if high < limit else FOLD_MARGIN * limit)
    assert all(c.model == model for c in cams)


def test_draws_below_the_bound_are_kept_and_the_others_mapped(monkeypatch):
    """The documented blocks (roll, pitch, vfov, ...) give the raw draws independently."""
    cls, drawn = _spy(monkeypatch, "brown_conrady", build=False)
    n = 150  # each drawn lens' fold costs ~40 ms
    pf.sample_cameras(n, 11, model="brown_conrady")
    preset = pf.panorama.PRESETS["training"]
    rng = np.random.default_rng(11)
    rng.uniform(*preset["roll_range"], n)
    rng.uniform(*preset["pitch_range"], n)
    raw = rng.uniform(*preset["vfov_range"], n)
    low, high = preset["vfov_range"]
    moved = 0
    for (vfov, lens), first in zip(drawn, raw, strict=True):
        top = FOLD_MARGIN * cls.max_vfov(lens)
        if first < top or high < cls.max_vfov(lens):
            assert vfov == first
        else:
            moved += 1
            assert vfov == pytest.approx(low + (first - top) * (top - low) / (high - top))
            assert low <= vfov <= top
    assert 0.01 * n < moved < 0.2 * n  # ~6 %: the lenses that fold below 120°


def test_a_narrow_lens_draws_uniformly_below_its_fold(monkeypatch):
    """One lens seeing ~88°: vfov uniform in [30°, 0.99 · its max], never beyond."""
    cls, drawn = _spy(monkeypatch, "brown_conrady", build=False)
    lens = {p.name: 0.0 for p in cls.parameters} | {"k1": -0.3, "k2": -0.03}
    ranges = {k: (v, v) for k, v in lens.items()}
    pf.sample_cameras(4000, 0, model="brown_conrady", parameter_ranges=ranges)
    assert all(d[1] == lens for d in drawn)
    top = FOLD_MARGIN * cls.max_vfov(lens)
    low = math.radians(30)
    assert math.radians(80) < top < math.radians(120)
    v = np.array([d[0] for d in drawn])
    assert v.min() >= low
    assert v.max() <= top
    # uniform on [low, top]: mean within 4 standard errors, both ends reached
    sigma = (top - low) / math.sqrt(12 * v.size)
    assert abs(v.mean() - (low + top) / 2) < 4 * sigma
    assert v.min() < low + 0.01 * (top - low)
    assert v.max() > top - 0.01 * (top - low)


def test_an_impossible_request_says_so_in_one_sentence():
    with pytest.raises(pf.InvalidInputError) as info:
        pf.sample_cameras(
            2,
            0,
            model="brown_conrady",
            parameter_ranges={"k1": (-0.3, -0.3)},
            vfov_range=(1.6, 1.7),
        )
    message = str(info.value)
    assert re.match(
        r"vfov_range starts at 1\.6 radians, but a brown_conrady camera with k1=-0\.3, k2=\S+, "
        r".* sees at most [\d.]+ radians \(its fold\); lower vfov_range or narrow "
        r"parameter_ranges$",
        message,
    )


def test_the_vfov_message_of_a_lens_reads_as_a_sentence():
    with pytest.raises(pf.InvalidInputError) as info:
        pf.BrownConrady.from_fov(32, 32, 1.7, k1=-0.3, k2=0.01)
    message = str(info.value)
    assert re.match(
        r"vfov must lie in \(0, [\d.]+\) radians for a brown_conrady camera with "
        r"k1=-0\.3, k2=0\.01, p1=0, .*s4=0; got 1\.7$",
        message,
    )
    assert message.count(" for ") == 1
    assert "did you mean" not in message
    with pytest.raises(pf.InvalidInputError, match=r"for a pinhole camera; got 60; did you mean"):
        pf.Pinhole.from_fov(32, 32, 60)


@pytest.fixture(scope="module")
def panoramas(tmp_path_factory):
    folder = tmp_path_factory.mktemp("panos")
    pf.write_image(folder / "room.png", pf.synthetic_panorama(128, 64, seed=0))
    return folder


@pytest.mark.parametrize("model", samplable_models())
def test_pfields_dataset_works_for_every_model_it_offers(tmp_path, panoramas, capsys, model):
    views = 40 if model in ("brown_conrady", "division") else 6
    out = tmp_path / "out"
    args = ["dataset", str(panoramas), str(out), "--model", model, "--quiet"]
    args += ["--views-per-panorama", str(views), "--size", "24x16"]
    assert main(args) == 0, capsys.readouterr().err
    dataset = pf.dataset.open(out)
    assert len(dataset) == views
    assert {r.camera.model for r in dataset} == {model}
    assert dataset[views - 1].field.shape == (16, 24)
