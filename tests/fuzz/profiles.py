"""Hypothesis settings of the fuzz suite: ``ci`` (fast, derandomised) and ``deep``."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, Phase, settings

PROFILE = os.environ.get("PFIELDS_FUZZ", "ci")
if PROFILE not in ("ci", "deep"):
    raise RuntimeError(f"PFIELDS_FUZZ must be 'ci' or 'deep'; got {PROFILE!r}")
DEEP = PROFILE == "deep"


#: ``PFIELDS_FUZZ_EXAMPLES=N`` overrides every test's number of examples (surveys).
EXAMPLES = os.environ.get("PFIELDS_FUZZ_EXAMPLES")


def fuzz(ci: int = 12, deep: int = 1000) -> settings:
    """Settings with ``ci`` examples in the ci profile and ``deep`` in the deep one."""
    count = int(EXAMPLES) if EXAMPLES else deep if DEEP else ci
    return settings(
        max_examples=count,
        derandomize=not DEEP,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
        # Survey mode records every escape instead of failing: no shrinking needed.
        phases=SURVEY_PHASES if os.environ.get("PFIELDS_FUZZ_SURVEY") else tuple(Phase),
    )


SURVEY_PHASES = (Phase.explicit, Phase.reuse, Phase.generate)
