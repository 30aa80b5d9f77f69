"""pfields never imports torch; pfields.torch fails with a clear message without it."""

from __future__ import annotations

import subprocess
import sys


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)


def test_import_pfields_does_not_import_torch() -> None:
    res = _run("import sys, pfields, pfields.testing; print('torch' in sys.modules)")
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"


def test_pfields_torch_without_torch_raises_helpful_import_error() -> None:
    # a None entry in sys.modules makes `import torch` raise ImportError, as if absent
    res = _run(
        "import sys; sys.modules['torch'] = None\n"
        "try:\n"
        "    from pfields import torch\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    assert res.returncode == 0, res.stderr
    assert "pip install pfields[torch]" in res.stdout
