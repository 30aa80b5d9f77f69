"""What ``import pfields`` loads, and that it leaves NumPy's array-API namespace whole."""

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
late = [xp.testing is numpy.testing, xp.f2py is numpy.f2py, xp.char is numpy.char]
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
def test_import_pfields_skips_numpy_f2py_and_testing() -> None:
    code = (
        "import sys, pfields; "
        "print(sorted(m for m in ('numpy.f2py', 'numpy.testing') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.slow
def test_numpy_namespace_is_the_same_with_or_without_pfields() -> None:
    plain = probe("")
    after = probe("import pfields")
    before = probe("import array_api_compat.numpy\nimport pfields")
    for seen in (after, before):
        assert seen["names"] == plain["names"]
        assert seen["all"] == plain["all"]
        assert seen["star"] == plain["star"]
        assert seen["late"] == [True, True, True]
    assert {"testing", "f2py"} <= set(plain["names"])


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
