"""A panorama changed between runs is re-rendered, never mixed with its old views (issue 26)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

import pfields as pf
from pfields import dataset as ds
from pfields.dataset.job import SOURCES
from pfields.dataset.sources import fingerprint

CONFIG = ds.DatasetConfig(views_per_panorama=3, width=24, height=16)


def files_of(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".pfields.lock"
    }


def change(path: Path) -> None:
    """A new content of the same size: the panorama's negative."""
    pf.write_image(path, 255 - pf.read_image(path))


@pytest.fixture
def src(tmp_path) -> Path:
    folder = tmp_path / "src"
    folder.mkdir()
    for seed, name in ((0, "a"), (1, "b")):
        pf.write_image(folder / f"{name}.png", pf.synthetic_panorama(128, 64, seed=seed))
    return folder


def test_fingerprints_are_size_and_sha256(tmp_path):
    path = tmp_path / "x.bin"
    data = bytes(range(256)) * 5000  # over one read chunk
    path.write_bytes(data)
    assert fingerprint(str(path)) == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def test_the_sources_are_recorded_in_the_manifest_and_beside_it(tmp_path, src):
    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    expected = {name: fingerprint(str(src / name)) for name in ("a.png", "b.png")}
    assert json.loads((out / SOURCES).read_text()) == expected
    for line in (out / ds.MANIFEST).read_text().splitlines():
        record = json.loads(line)
        source = expected[record["panorama"]]
        assert (record["panorama_size"], record["panorama_sha256"]) == (
            source["size"],
            source["sha256"],
        )


@pytest.mark.parametrize("more_views", [False, True], ids=["resume", "extend"])
def test_a_changed_panorama_is_rendered_again_on_resume_and_extension(tmp_path, src, more_views):
    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    (out / "fields" / "b_0002.npz").unlink()  # an unfinished view: the run resumes
    change(src / "a.png")
    config = ds.DatasetConfig(views_per_panorama=4, width=24, height=16) if more_views else CONFIG
    summary = ds.generate(config, src, out, progress=False)
    assert summary.changed == ["a.png"]
    assert "re-rendered a.png: it changed since its views were made" in summary.report()
    views = config.views_per_panorama
    assert summary.written == views + 1 + (views - CONFIG.views_per_panorama)
    # exactly what a fresh run on the new panoramas writes: no old view is left
    fresh = tmp_path / "fresh"
    ds.generate(config, src, fresh, progress=False)
    assert files_of(out) == files_of(fresh)
    again = ds.generate(config, src, out, progress=False)
    assert (again.changed, again.written) == ([], 0)


def test_an_interrupted_rerender_never_leaves_old_views_beside_new_ones(tmp_path, src, monkeypatch):
    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    old_image = (out / "images" / "a_0002.png").read_bytes()
    change(src / "a.png")
    from pfields.dataset import job

    real = job.make_view
    made = []

    def stop_after_one(*args, **kwargs):
        if made:
            raise KeyboardInterrupt
        made.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(job, "make_view", stop_after_one)
    with pytest.raises(KeyboardInterrupt):
        ds.generate(CONFIG, src, out, progress=False, workers=1)
    monkeypatch.undo()
    left = sorted(p.name for p in (out / "images").iterdir() if p.name.startswith("a_"))
    assert left == ["a_0000.png"]  # the new view; the old ones were removed first
    assert not (out / "images" / "a_0002.png").exists()
    summary = ds.generate(CONFIG, src, out, progress=False)
    assert summary.changed == []  # recorded before rendering: the rest is resumed
    assert (out / "images" / "a_0002.png").read_bytes() != old_image
    fresh = tmp_path / "fresh"
    ds.generate(CONFIG, src, fresh, progress=False)
    assert files_of(out) == files_of(fresh)


def test_a_dataset_made_before_fingerprints_is_resumed_and_recorded(tmp_path, src):
    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    (out / SOURCES).unlink()
    summary = ds.generate(CONFIG, src, out, progress=False)
    assert (summary.changed, summary.written) == ([], 0)
    assert (out / SOURCES).exists()


def test_an_unreadable_panorama_fails_alone(tmp_path, src):
    out = tmp_path / "out"
    (src / "c.png").symlink_to(tmp_path / "missing.png")  # listed, cannot be read
    summary = ds.generate(CONFIG, src, out, progress=False)
    assert list(summary.failed) == ["c.png"]
    assert summary.failed["c.png"].startswith("not a readable image")
    assert len(ds.open(out)) == 2 * CONFIG.views_per_panorama


def test_a_tampered_sources_file_is_refused(tmp_path, src):
    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    (out / SOURCES).write_text("[1]")
    with pytest.raises(pf.PFieldsError, match=r"sources\.json is not a panorama"):
        ds.generate(CONFIG, src, out, progress=False)
    (out / SOURCES).write_text("[" * 100_000)
    with pytest.raises(pf.PFieldsError, match=r"sources\.json is not valid JSON"):
        ds.generate(CONFIG, src, out, progress=False)


def test_a_manifest_write_failing_part_way_keeps_the_previous_manifest(tmp_path, src, monkeypatch):
    import errno

    from pfields.dataset import job

    out = tmp_path / "out"
    ds.generate(CONFIG, src, out, progress=False)
    before = (out / ds.MANIFEST).read_bytes()
    real = job._records
    calls = []

    def full_disk(chunk):
        if calls:
            raise OSError(errno.ENOSPC, "No space left on device")
        calls.append(chunk)
        return real(chunk)

    monkeypatch.setattr(job, "_records", full_disk)
    more = ds.DatasetConfig(views_per_panorama=4, width=24, height=16)
    with pytest.raises(OSError, match="No space left"):
        ds.generate(more, src, out, progress=False)
    assert calls  # the first panorama's lines were written to the temporary
    assert (out / ds.MANIFEST).read_bytes() == before
    assert not [p for p in out.iterdir() if p.name.startswith(".pfields-tmp-")]
