"""The Hypothesis settings every property suite runs under (``tests/**/test_*_properties.py``),
and the strategy they share: a good input with a few bytes edited.

In the suite (CI) the examples are derandomized: the same inputs every run, so a failure is
reproducible and the suites' time is known (all of them together well under 2 minutes).
``tools/property_soak.py`` runs the same suites with random seeds and more examples by setting
``TIREBENCH_PROPERTY_SEEDS=random`` (the seed then comes from ``--hypothesis-seed``) and
``TIREBENCH_PROPERTY_SCALE`` (how many times the suite's examples).  No example database is kept:
a failure is reproduced from its seed, not from files left in the checkout.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

#: Random seeds (``tools/property_soak.py``) instead of the suite's fixed examples.
RANDOM_SEEDS = os.environ.get("TIREBENCH_PROPERTY_SEEDS", "fixed") == "random"
#: How many times its examples a property runs under random seeds.
SCALE = int(os.environ.get("TIREBENCH_PROPERTY_SCALE", "1")) if RANDOM_SEEDS else 1


def property_settings(max_examples: int) -> settings:
    """``max_examples`` derandomized examples, or ``SCALE`` times as many random ones; no
    deadline (a loaded 2-core machine is slow, not wrong: the tests bound their own time)."""
    return settings(
        derandomize=not RANDOM_SEEDS,
        max_examples=max_examples * SCALE,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


@st.composite
def byte_edits(draw: st.DrawFn, original: bytes) -> bytes:
    """``original`` with one to four bytes replaced, inserted or deleted."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data) - 1))
        kind = draw(st.sampled_from(["replace", "insert", "delete"]))
        byte = draw(st.integers(0, 255))
        if kind == "replace":
            data[at] = byte
        elif kind == "insert":
            data.insert(at, byte)
        else:
            del data[at]
    return bytes(data)
