"""Root pytest configuration: which doctests of ``src/pfields`` to collect.

The doctests run against the package in ``src/`` (an editable install, as the README's).
Where ``pfields`` is installed from elsewhere (a wheel, or ``pip install .`` from an
unpacked sdist), the tests run against that installation and the copy in ``src/`` is not
collected: importing it beside the installed package would give two copies of every class.
The torch layer's doctests need torch.
"""

import importlib.util
from pathlib import Path

_SRC = Path(__file__).resolve().parent / "src"
_spec = importlib.util.find_spec("pfields")
_from_src = _spec is not None and _spec.origin is not None and _SRC in Path(_spec.origin).parents

collect_ignore_glob = [] if importlib.util.find_spec("torch") else ["src/pfields/torch/*"]
if not _from_src:
    collect_ignore_glob.append("src/pfields/*")
