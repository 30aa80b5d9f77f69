"""The documentation builds without warnings, and the gallery page shows every picture."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: Pages that other branches are writing and existing pages already link to. Until a page
#: exists, the only warning allowed about it is a link to it that is not found; once it
#: exists the build must be fully strict.
PENDING = ("interop.md", "testing.md")


def test_gallery_page_shows_every_png_and_only_existing_ones():
    text = (DOCS / "gallery.md").read_text(encoding="utf-8")
    shown = set(re.findall(r"!\[[^\]]*\]\((gallery/[^)\s]+\.png)\)", text))
    on_disk = {f"gallery/{p.name}" for p in (DOCS / "gallery").glob("*.png")}
    assert on_disk, "docs/gallery holds no PNG; run the examples"
    assert sorted(on_disk - shown) == [], "PNGs not shown on docs/gallery.md"
    assert sorted(shown - on_disk) == [], "docs/gallery.md shows PNGs that do not exist"


@pytest.mark.slow
def test_mkdocs_build_is_strict_clean(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    pytest.importorskip("mkdocstrings_handlers.python")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    log = result.stdout + result.stderr
    warnings = [line for line in log.splitlines() if "WARNING" in line or "ERROR" in line]
    missing = [p for p in PENDING if not (DOCS / p).exists()]
    names = "|".join(map(re.escape, missing))
    allowed = re.compile(rf"contains a link '({names})', but the target is not found")
    unexpected = [w for w in warnings if not (missing and allowed.search(w))]
    assert unexpected == [], log[-4000:]
    if not missing:
        assert result.returncode == 0, log[-4000:]
    assert (tmp_path / "site" / "index.html").exists()
    assert (tmp_path / "site" / "api" / "viz" / "index.html").exists()
