"""Property test of the bag reader over mutated bytes of a real bag (Hypothesis, fixed seed;
``tools/property_soak.py`` runs more with random seeds).

The bag is an offline closed-loop run written by the recorder's writer (small chunks, the run and
counts records); each example flips bits in it, overwrites a span with arbitrary bytes, cuts it
short or inserts and deletes bytes, with or without its metadata.yaml.  Every example goes
through the fault corpus's own checks (``tools/bag_fault_run.py``): the loader under both damage
policies, ``tirebench info`` and ``tirebench recover`` (the new bag read back), each ending in the
intact bag's values (over what it covers, with a warning when that is not everything) or one
line — never a traceback, never a silently wrong value — and within a bounded time.
"""

from __future__ import annotations

import itertools
import time
import warnings

import pytest
from bag_corpus_support import corpus_module
from hypothesis import given
from hypothesis import strategies as st
from property_settings import property_settings

from tirebench_bag import load_bag

FIXED = property_settings(30)
#: Seconds one example may take through the three tools (~1 s here, at load 3): a reader that
#: loops or waits on a mutated length fails by this, not by the suite's timeout.
EXAMPLE_BOUND = 60.0
_numbers = itertools.count()


@pytest.fixture(scope="module")
def real_bag(tmp_path_factory, bagkit, offline_run, short_maneuver_file):
    bag = bagkit.write_closed_loop_bag(
        offline_run("pi", short_maneuver_file),
        tmp_path_factory.mktemp("reader_properties") / "bag",
        "pi",
        run_id="0123456789abcdef",
        counts=True,
        chunk_size=8000,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bag, next(bag.glob("*.mcap")).read_bytes(), load_bag(bag)


@st.composite
def mutation(draw: st.DrawFn, size: int) -> tuple[str, list[tuple[int, int, bytes]]]:
    """A kind and its edits (offset, bytes removed, bytes put in) in the file of ``size``."""
    offset = st.integers(0, size - 1)
    kind = draw(st.sampled_from(["flips", "span", "cut", "splice"]))
    if kind == "flips":
        edits = [
            (at, 0, bytes([1 << draw(st.integers(0, 7))]))
            for at in draw(st.lists(offset, min_size=1, max_size=20))
        ]
    elif kind == "span":
        edits = [(draw(offset), 0, draw(st.binary(min_size=1, max_size=64)))]
    elif kind == "cut":
        edits = [(draw(offset), size, b"")]
    else:
        edits = [
            (draw(offset), draw(st.integers(0, 8)), draw(st.binary(max_size=8)))
            for _ in range(draw(st.integers(1, 3)))
        ]
    return kind, edits


def mutated(data: bytes, kind: str, edits: list[tuple[int, int, bytes]]) -> bytes:
    out = bytearray(data)
    for at, removed, put in sorted(edits, reverse=True):  # from the end: offsets stay valid
        if kind == "flips":
            out[at] ^= put[0]
        elif kind == "span":
            out[at : at + len(put)] = put
        else:
            out[at : at + removed] = put
    return bytes(out)


@FIXED
@given(data=st.data(), metadata=st.booleans())
def test_any_mutation_of_a_real_bag_reads_right_or_is_refused_in_one_line(
    real_bag, tmp_path, data, metadata
):
    bag, original, intact = real_bag
    corpus = corpus_module()
    kind, edits = data.draw(mutation(len(original)))
    name = f"{kind}_{next(_numbers)}"
    path = corpus._copy_bag(bag, tmp_path / name, mutated(original, kind, edits), metadata)
    case = corpus.Case(name, kind, str(path), repr(edits)[:200])
    began = time.monotonic()
    outcomes = [
        *corpus._run.check_loader(case, intact),
        *corpus._run.check_info(case),
        *corpus._run.check_recover(case, intact, tmp_path / "work"),
    ]
    elapsed = time.monotonic() - began
    failures = [f"{o.tool}: {o.detail}" for o in outcomes if o.result == "FAIL"]
    assert not failures, (case.detail, failures)
    assert elapsed < EXAMPLE_BOUND, (case.detail, elapsed)
