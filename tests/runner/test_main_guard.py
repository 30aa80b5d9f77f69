"""The documented limit of local worker pools: the workers import the user's main script.

docs/cluster.md: "The ``if __name__ == "__main__":`` guard is needed by every program that
starts processes". Python's ``forkserver`` (and ``spawn``) start method imports the main
module in the server under another name (``__mp_main__``), so its module-level code runs
again there; what the guard protects does not. This test keeps that statement true: a
guarded script runs its pool to the right result, its module level runs again outside
``__main__``, and its guarded part runs once.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap


def test_a_guarded_script_runs_its_pool_and_its_guarded_part_once(tmp_path):
    log = tmp_path / "imports.txt"
    script = tmp_path / "job.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import math
            with open({str(log)!r}, "a") as f:
                print(__name__, file=f)

            if __name__ == "__main__":
                from pfields.runner.workers import process_pool
                with process_pool(2) as pool:
                    print(sum(pool.map(math.isqrt, range(100))))
                with open({str(log)!r}, "a") as f:
                    print("guarded", file=f)
            """
        )
    )
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(sum(int(n**0.5) for n in range(100)))
    names = log.read_text().split()
    assert names.count("__main__") == 1
    assert names.count("guarded") == 1
    assert "__mp_main__" in names  # the limit: the main script is imported again
