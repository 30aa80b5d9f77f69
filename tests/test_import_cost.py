"""What ``import pfields`` loads, and that it leaves NumPy's array-API namespace whole.

Which of NumPy's submodules ``import pfields`` avoids depends on how ``array_api_compat``
builds its namespace (a dependency's internals): the saving is measured by
``benchmarks/import_time.py``, not asserted here. What is asserted holds for any release:
the namespace lists, star-imports and resolves the same names with pfields as without.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import pytest

#: A fresh interpreter's view of ``array_api_compat.numpy`` after ``FIRST``: its names,
#: which of NumPy's submodules were imported, and whether the late ones resolve.
PROBE = """
import json, sys
{first}
import numpy, array_api_compat.numpy as xp
loaded = sorted(m for m in ("numpy.f2py", "numpy.testing") if m in sys.modules)
names = sorted(dir(xp))
star = {{}}
exec("from array_api_compat.numpy import *", star)
late = {{n: getattr(xp, n, None) is getattr(numpy, n, None) for n in ("testing", "f2py", "char")}}
print(json.dumps({{"loaded": loaded, "names": names, "all": sorted(xp.__all__),
                  "star": sorted(k for k in star if k != "__builtins__"), "late": late}}))
"""


def probe(first: str) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(first=first)],
        capture_output=True,
        text=True,
        check=True,
    )
    result: dict[str, Any] = json.loads(out.stdout)
    return result


@pytest.mark.slow
def test_numpy_namespace_is_the_same_with_or_without_pfields() -> None:
    plain = probe("")
    after = probe("import pfields")
    before = probe("import array_api_compat.numpy\nimport pfields")
    for seen in (after, before):
        assert seen["names"] == plain["names"]
        assert seen["all"] == plain["all"]
        assert seen["star"] == plain["star"]
        assert seen["late"] == plain["late"]


@pytest.mark.slow
def test_one_command_imports_only_its_own_modules() -> None:
    code = (
        "import contextlib, io, sys\n"
        "from pfields.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out, contextlib.suppress(SystemExit):\n"
        "    main(['dataset', '--help'])\n"
        "assert '--views-per-panorama' in out.getvalue()\n"
        "print(sorted(m for m in ('pfields.calibration', 'pfields.evaluation', "
        "'pfields.interop', 'pfields.cli.calibrate') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
