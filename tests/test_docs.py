"""The documentation builds without warnings or literal Sphinx roles, every Python snippet in
``docs/*.md`` runs (or is marked a fragment), and the gallery page shows every picture.

A fenced ``python`` block runs in the test suite, in order with the page's other blocks in
one namespace (a page may build on itself), in an empty working directory. A block that
cannot run on its own — a tour with placeholder names, a signature, code that needs a
photo, a checkpoint or a package pfields does not install — is marked by an HTML comment
on the line before its opening fence (invisible on the rendered page)::

    <!-- fragment: why it cannot run -->
"""

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: A Python block: its fence, an optional fragment comment on the line before.
FENCE = re.compile(
    r"^(?:<!--\s*(?P<fragment>fragment\b[^\n]*?)\s*-->\n)?"
    r"```python[ \t]*\n(?P<code>.*?)^```[ \t]*$",
    re.S | re.M,
)
#: A Sphinx cross-reference role, as written or as Markdown renders it (backticks → <code>).
ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|exc|data|obj|const):(?:`|<code>)")


@dataclasses.dataclass(frozen=True)
class Snippet:
    page: str
    line: int
    code: str
    fragment: bool


def snippets(path: Path) -> list[Snippet]:
    text = path.read_text(encoding="utf-8")
    return [
        Snippet(
            path.name,
            text.count("\n", 0, m.start("code")) + 1,
            m.group("code"),
            m.group("fragment") is not None,
        )
        for m in FENCE.finditer(text)
    ]


PAGES = sorted(p for p in DOCS.glob("*.md") if snippets(p))
#: Pages whose snippets take seconds (the torch page builds networks).
SLOW_PAGES = {"torch.md"}


def test_the_snippet_parser_sees_every_python_block_and_every_marker() -> None:
    for path in DOCS.glob("*.md"):
        text = path.read_text(encoding="utf-8")
        found = snippets(path)
        assert len(found) == len(re.findall(r"^```python", text, re.M)), path.name
        markers, fenced = 0, False
        for line in text.splitlines():
            if line.startswith("```"):
                fenced = not fenced
            elif not fenced and re.match(r"<!--\s*fragment\b", line):
                markers += 1
        assert markers == sum(s.fragment for s in found), f"{path.name}: a stray fragment marker"


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=[pytest.mark.slow] if p.name in SLOW_PAGES else []) for p in PAGES],
    ids=[p.name for p in PAGES],
)
def test_every_python_snippet_runs_or_is_a_fragment(path, tmp_path, monkeypatch):
    runnable = [s for s in snippets(path) if not s.fragment]
    if not runnable:
        pytest.skip(f"{path.name} has only fragments")
    if any(
        re.search(r"^\s*(import torch|from pfields import torch)", s.code, re.M) for s in runnable
    ):
        pytest.importorskip("torch")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": f"docs_{path.stem}"}
    for s in runnable:
        exec(compile(s.code, f"docs/{s.page}:{s.line}", "exec"), namespace)


def test_no_sphinx_roles_in_the_docstrings() -> None:
    # mkdocstrings does not interpret :class:`X`; cross-references are [`X`][pfields.X]
    found = [
        f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}"
        for path in sorted((ROOT / "src").rglob("*.py"))
        for text in [path.read_text(encoding="utf-8")]
        for m in ROLE.finditer(text)
    ]
    assert found == []


def test_the_role_pattern_catches_what_markdown_makes_of_a_role() -> None:
    markdown = pytest.importorskip("markdown")
    html = markdown.markdown("See :class:`Camera` and :py:meth:`Camera.project`.")
    assert len(ROLE.findall(html)) == 2
    assert ROLE.findall(":func:`pfields.calibrate`") != []
    assert ROLE.findall("[`Camera`][pfields.Camera] and the class: `Camera`") == []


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
    site = tmp_path / "site"
    assert (site / "index.html").exists()
    assert (site / "api" / "viz" / "index.html").exists()
    # no literal Sphinx role reaches a rendered page
    roles = [
        f"{page.relative_to(site)}: {m.group(0)}"
        for page in sorted(site.rglob("*.html"))
        for m in ROLE.finditer(page.read_text(encoding="utf-8"))
    ]
    assert roles == []


#: Characters a line of a shell command may have and still fit its code box (the rendered
#: pages' boxes hold about 80 monospace characters beside the navigation).
BOX = 72


@pytest.mark.parametrize("path", [ROOT / "README.md", DOCS / "index.md"], ids=lambda p: p.name)
def test_install_commands_fit_their_boxes(path):
    text = path.read_text(encoding="utf-8")
    lines = [
        line
        for block in re.findall(r"^```(?:bash|console|text)\n(.*?)^```", text, re.S | re.M)
        for line in block.splitlines()
    ]
    assert lines
    assert [line for line in lines if len(line) > BOX] == []
