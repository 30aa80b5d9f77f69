"""The layers of docs/architecture.md, enforced: imports go down, privates stay home.

Parses every module of ``src/pfields`` (imports inside functions included) and fails on

- an import of a higher layer, or of another package of the same layer;
- an import of another package's private module or private name;
- ``x._name`` on another package's private attribute (the camera model protocol,
  ``pfields.cameras.MODEL_PROTOCOL``, excepted);
- a camera-model name written as a string outside ``pfields.cameras``;
- model math (projections, the world up, the pinhole normalisation) outside
  ``pfields.cameras`` (``MODEL_MATH_ELSEWHERE`` lists the exceptions and why);
- ``import cv2`` / ``scipy`` by ``import pfields``.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import pfields as pf
from pfields.cameras import MODEL_PROTOCOL

SRC = Path(__file__).resolve().parents[1] / "src" / "pfields"

#: The layer of each top-level module or package of pfields (docs/architecture.md).
LAYERS: dict[str, int] = {
    "errors": 0,
    "_checks": 0,
    "_files": 0,
    "_blocks": 0,
    "_contours": 0,
    "_version": 0,
    "_opencv": 0,
    "_backend": 0,
    "_fastmath": 0,
    "_compiled": 0,
    "_numba": 0,
    "_crc": 0,
    "conventions": 0,
    "limits": 0,
    "cameras": 1,
    "fields": 2,
    "io": 2,
    "transforms": 3,
    "metrics": 3,
    "calibration": 3,
    "panorama": 3,
    "horizon": 3,
    "applications": 4,
    "viz": 4,
    "interop": 4,
    "testing": 4,
    "torch": 4,
    "runner": 4,
    "dataset": 5,
    "evaluation": 5,
    "demo": 5,
    "batch": 5,
    "cli": 6,
    "__main__": 6,
}
#: Same-layer imports the architecture allows, (importer, imported): the core modules use
#: each other, files are fields on disk, ``python -m pfields`` is the command line.
CORE = (
    "errors",
    "_checks",
    "_blocks",
    "_files",
    "_contours",
    "_version",
    "_opencv",
    "_backend",
    "_fastmath",
    "_compiled",
    "_numba",
    "_crc",
    "conventions",
    "limits",
)
#: The core's private modules, which every layer may use (the validation vocabulary, row
#: blocks, atomic writes, contours, the version, OpenCV, array namespaces, atan2, the
#: compiled kernels' switch and numba's options).
SHARED_PRIVATE = tuple(m for m in CORE if m.startswith("_"))
ALLOWED_SIDEWAYS: set[tuple[str, str]] = {
    *((a, b) for a in CORE for b in CORE),
    ("io", "fields"),
    ("__main__", "cli"),
}
#: The root package re-exports the public names; it may import anything.
ROOT = "__init__"


def modules(root: Path = SRC) -> list[tuple[str, Path]]:
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        out.append((".".join(rel.parts), path))
    return out


def top(dotted: str) -> str:
    return dotted.split(".")[0]


def resolve(module: str, path: Path, node: ast.ImportFrom) -> str | None:
    """The imported module, relative to pfields (None for third-party modules)."""
    if node.level == 0:
        name = node.module or ""
        return name[len("pfields.") :] if name.startswith("pfields.") else None
    package = module.split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def imports(module: str, path: Path) -> list[tuple[str, list[str], int]]:
    """``(imported module, imported names, line)`` for every pfields import of a module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = resolve(module, path, node)
            if target is not None:
                out.append((target, [a.name for a in node.names], node.lineno))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("pfields."):
                    out.append((alias.name[len("pfields.") :], [], node.lineno))
    return out


def test_every_module_has_a_layer() -> None:
    missing = {top(m) for m, _ in modules()} - set(LAYERS) - {ROOT}
    assert not missing, f"add these to LAYERS and docs/architecture.md: {sorted(missing)}"


def import_problems(root: Path = SRC) -> list[str]:
    """Every upward, sideways or private import under ``root``."""
    problems = []
    for module, path in modules(root):
        home = top(module)
        if home == ROOT:
            continue
        for target, names, line in imports(module, path):
            # "from . import x" at the root imports a sibling top-level module
            targets = [(n, []) for n in names] if not target else [(target, names)]
            for dotted, imported in targets:
                other = top(dotted)
                if other in (home, ROOT):
                    continue
                where = f"{path.relative_to(root)}:{line}"
                if LAYERS[other] > LAYERS[home]:
                    problems.append(f"{where}: {home} (layer {LAYERS[home]}) imports {dotted} "
                                    f"(layer {LAYERS[other]})")  # fmt: skip
                elif LAYERS[other] == LAYERS[home] and (home, other) not in ALLOWED_SIDEWAYS:
                    problems.append(f"{where}: {home} imports {dotted} of its own layer")
                inner = dotted.split(".")[1:]
                if any(part.startswith("_") for part in inner):
                    problems.append(f"{where}: {home} imports the private module {dotted}")
                private = [n for n in imported if n.startswith("_") and not n.startswith("__")]
                if private and other not in SHARED_PRIVATE:
                    problems.append(f"{where}: {home} imports private {private} from {dotted}")
    return problems


def test_imports_go_down_and_privates_stay_home() -> None:
    problems = import_problems()
    assert not problems, "\n".join(problems)


def defined_names(root: Path = SRC) -> dict[str, set[str]]:
    """Names defined in each top-level package (defs, classes, stores, ``"_x"`` strings)."""
    out: dict[str, set[str]] = {}
    for module, path in modules(root):
        names = out.setdefault(top(module), set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(node.name)
            elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
                names.add(node.attr)
            elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
            elif (  # __slots__ entries and object.__setattr__(self, "_x", ...)
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and re.fullmatch(r"_[a-z]\w*", node.value)
            ):
                names.add(node.value)
    return out


def attribute_problems(root: Path = SRC) -> list[str]:
    """Every ``x._name`` under ``root`` reaching into another package's privates."""
    defined = defined_names(root)
    owners: dict[str, set[str]] = {}
    for package, names in defined.items():
        for name in names:
            owners.setdefault(name, set()).add(package)
    problems = []
    for module, path in modules(root):
        home = top(module)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Attribute):
                continue
            name = node.attr
            if not name.startswith("_") or name.startswith("__") or name in MODEL_PROTOCOL:
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            homes = owners.get(name)
            if homes and home not in homes:
                problems.append(
                    f"{path.relative_to(root)}:{node.lineno}: {home} uses .{name} of "
                    f"{sorted(homes)}"
                )
    return problems


def test_no_private_attribute_of_another_package_is_used() -> None:
    problems = attribute_problems()
    assert not problems, "\n".join(problems)


def test_the_checks_catch_what_they_forbid(tmp_path: Path) -> None:
    """A copy of the tree with three violations added: each one is reported."""
    import shutil

    copy = tmp_path / "pfields"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__"))
    with (copy / "cameras" / "pinhole.py").open("a", encoding="utf-8") as f:
        f.write("\nfrom ..transforms import Crop  # upward\n")
    with (copy / "metrics" / "cameras.py").open("a", encoding="utf-8") as f:
        f.write("\nfrom ..cameras._base import _finish  # private\n")
        f.write("\ndef peek(field):\n    return field._up  # another package's private\n")
    problems = import_problems(copy)
    assert any("cameras (layer 1) imports transforms" in p for p in problems)
    assert any("private module cameras._base" in p for p in problems)
    assert any("._up of ['fields']" in p for p in attribute_problems(copy))


def test_model_names_are_written_only_in_cameras() -> None:
    names = "|".join(re.escape(n) for n in pf.MODELS)
    literal = re.compile(rf"""["']({names})["']""")
    problems = []
    for module, path in modules():
        if top(module) == "cameras":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {
            id(n.body[0].value)
            for n in ast.walk(tree)
            if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and n.body
            and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)
        }
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and id(node) not in docstrings
                and literal.fullmatch(repr(node.value))
            ):
                problems.append(f"{path.relative_to(SRC)}:{node.lineno}: {node.value!r}")
    assert not problems, "model names outside pfields.cameras:\n" + "\n".join(problems)


def test_no_isinstance_on_model_classes_in_the_operations() -> None:
    classes = "|".join(c.__name__ for c in pf.MODELS.values())
    pattern = re.compile(rf"isinstance\([^)]*\b({classes})\b|type\([^)]*\) is ({classes})\b")
    problems = []
    for package in ("transforms", "fields.py", "panorama", "calibration/solve.py"):
        root = SRC / package
        for path in [root] if root.is_file() else sorted(root.rglob("*.py")):
            for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if pattern.search(line):
                    problems.append(f"{path.relative_to(SRC)}:{k}: {line.strip()}")
    assert not problems, "\n".join(problems)


#: The model math rule (test_model_math_lives_in_cameras). Outside ``pfields.cameras``
#: (which holds every model's projection, unprojection and differential, and the world up
#: ``a(roll, pitch)`` in ``cameras/rotation.py``) and the field's one formula
#: (``fields/_compute.field_kernel``, which only calls the camera's kernels), no module
#:
#: 1. defines a function named like a camera kernel: ``project``, ``unproject``,
#:    ``_project*``, ``_unproject*``, ``*_projection``, ``up_direction``, ``_differential*``;
#: 2. takes a trigonometric function of an expression naming ``roll`` or ``pitch`` (the
#:    world-up formula of ``cameras/rotation.py``);
#: 3. writes the pinhole normalisation ``(… − cx) / fx`` (or ``cy``, ``fy``): a camera's
#:    unprojection.
#:
#: The criterion is syntactic (names, not meaning), so it catches the copies that were
#: (pfields 0.1's torch/fields.py gives 13 findings: its pinhole and unified projections,
#: world up and closed form) and new ones
#: written the same way; a copy under other names would pass it.
KERNEL_NAME = re.compile(r"^_?(un)?project(_|$)|_projection$|^up_direction$|^_?differential")
TRIG = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "arcsin", "arccos", "arctan"}
TRIG |= {"arctan2", "sin_cos"}
#: Modules allowed model math outside cameras/, each with the reason; the test fails when
#: one of them no longer has any (so that the list stays exact).
MODEL_MATH_ELSEWHERE = {
    # closed-form residuals and analytic Jacobians of the fits (speed: no autograd, no
    # finite differences), tested against the cameras' fields
    "calibration/pinhole.py": "the pinhole fit's residuals and analytic Jacobian",
    "calibration/_compiled_kernels.py": "pinhole.py's residuals and Jacobian, compiled",
    "calibration/unified.py": "the unified fit's residuals and analytic Jacobian",
    "calibration/equirectangular.py": "the equirectangular fit's residuals and Jacobian",
    "calibration/initial.py": "the closed-form start of the pinhole fit (normalised rays)",
    "calibration/warm.py": "the generic fit's warm-started unprojection (K⁻¹ of a pixel)",
    # a law's test double: the model's own kernel with its rays rescaled (no formula)
    "testing/laws.py": "the ray-length law's camera, whose _unproject_c scales the model's",
}


def _mentioned(node: ast.AST) -> set[str]:
    out = set()
    for n in ast.walk(node):
        if isinstance(n, ast.Name):
            out.add(n.id)
        elif isinstance(n, ast.Attribute):
            out.add(n.attr)
    return out


def _callee(node: ast.Call) -> str | None:
    f = node.func
    return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None


def model_math_problems(root: Path = SRC) -> dict[str, list[str]]:
    """The model math rule's findings outside ``cameras/``, by file (relative to root)."""
    found: dict[str, list[str]] = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("cameras/"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            what = None
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                if KERNEL_NAME.search(node.name):
                    what = f"defines {node.name}()"
            elif isinstance(node, ast.Call) and _callee(node) in TRIG:
                if any(_mentioned(a) & {"roll", "pitch"} for a in node.args):
                    what = f"trig of roll/pitch: {ast.unparse(node)}"
            elif (
                isinstance(node, ast.BinOp)
                and isinstance(node.op, ast.Div)
                and _mentioned(node.right) & {"fx", "fy"}
                and isinstance(node.left, ast.BinOp)
                and isinstance(node.left.op, ast.Sub)
                and _mentioned(node.left.right) & {"cx", "cy"}
            ):
                what = f"pinhole normalisation: {ast.unparse(node)}"
            if what is not None:
                found.setdefault(rel, []).append(f"{rel}:{getattr(node, 'lineno', 0)}: {what}")
    return found


def test_model_math_lives_in_cameras() -> None:
    found = model_math_problems()
    problems = [p for rel, ps in found.items() if rel not in MODEL_MATH_ELSEWHERE for p in ps]
    assert not problems, "model math outside pfields.cameras:\n" + "\n".join(problems)
    stale = sorted(set(MODEL_MATH_ELSEWHERE) - set(found))
    assert not stale, f"no model math left in {stale}: remove them from MODEL_MATH_ELSEWHERE"


def test_the_model_math_check_catches_the_old_torch_layer(tmp_path: Path) -> None:
    # the three shapes of the copies pfields.torch.fields had (pfields 0.1)
    (tmp_path / "torch").mkdir()
    (tmp_path / "torch" / "fields.py").write_text(
        "import torch\n"
        "def pinhole_projection(fx, fy, cx, cy):\n"
        "    def project(s):\n"
        "        return s\n"
        "    return project\n"
        "def up_direction(roll, pitch):\n"
        "    return torch.sin(roll) * torch.cos(pitch)\n"
        "def field(x, cx, fx):\n"
        "    return (x - cx[..., None]) / fx\n",
        encoding="utf-8",
    )
    (tmp_path / "cameras").mkdir()
    (tmp_path / "cameras" / "pinhole.py").write_text(
        "def project(x, cx, fx):\n    return (x - cx) / fx\n", encoding="utf-8"
    )
    found = model_math_problems(tmp_path)
    assert list(found) == ["torch/fields.py"]
    text = "\n".join(found["torch/fields.py"])
    for what in ("pinhole_projection()", "project()", "up_direction()", "torch.sin(roll)"):
        assert what in text
    assert "torch.cos(pitch)" in text
    assert "pinhole normalisation: (x - cx[..., None]) / fx" in text


@pytest.mark.slow
def test_import_pfields_is_light() -> None:
    code = (
        "import sys, pfields; "
        "print(sorted(m for m in ('cv2', 'scipy', 'torch', 'hypothesis') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_opencv_comes_from_one_place() -> None:
    # pfields depends on no particular OpenCV wheel (docs/index.md); every module gets cv2
    # from pfields._opencv.opencv, which says what to install when none is there
    pattern = re.compile(r"^\s*(import cv2|from cv2 import)", re.M)
    offenders = [
        str(path.relative_to(SRC))
        for _, path in modules()
        if path.name != "_opencv.py" and pattern.search(path.read_text(encoding="utf-8"))
    ]
    assert offenders == []


def test_a_missing_opencv_says_what_to_install() -> None:
    # hide every cv2 from the import system, as in an environment with no OpenCV wheel
    code = (
        "import importlib.machinery as m\n"
        "find = m.PathFinder.find_spec\n"
        "m.PathFinder.find_spec = classmethod(\n"
        "    lambda cls, name, *a: None if name == 'cv2' else find(name, *a))\n"
        "import pfields as pf\n"
        "cam = pf.Pinhole.from_degrees(8, 6, vfov_deg=60)\n"
        "pf.perspective_field(cam)  # fields need no OpenCV\n"
        "try:\n"
        "    pf.viz.draw_field(None, pf.perspective_field(cam))\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert 'pip install "pfields[opencv]"' in out.stdout, out.stdout + out.stderr
    assert "opencv-contrib-python-headless" in out.stdout
