"""The repository names nothing outside itself: no machine paths, no external notes (issue 27).

A clone on another machine has none of the directories this one was developed on, so a path
into them — a source cited in a docstring, a file a tool reads, a directory a result names —
is a dangling reference there.  Every text file of the checkout (packages, README, docs,
tools, bench, tests, requirements; not .git, .venv or build outputs) is searched.

What is allowed is listed below, hit by hit: temporary paths a test or a tool makes or
passes at run time, which say nothing about where the repository lives.  The patterns are
written so that they do not match themselves (``[k]`` for ``k``), so this file needs no
exception of its own.
"""

from __future__ import annotations

import re

from architecture.product_tree import relative, repository_text_files

#: What may not appear, by what it points at.
FORBIDDEN = {
    "a path of the development machine's work tree": re.compile(r"/wor[k]/"),
    "notes or a specification kept outside the repository": re.compile(
        r"(?:\.\./)+share[d]\b|\bshare[d]/spe[c]\b|\bshare[d] note[s]\b|\bMODE[L]\.md\b"
    ),
    "a home directory": re.compile(r"/hom[e]/\w|/User[s]/\w|(?<![\w.])/roo[t]\b"),
    "a temporary directory": re.compile(r"(?<![\w.])/tm[p]\b"),
}

#: (file, exact text) pairs that are legitimate: what they are is said beside each.
ALLOWED = {
    # Test data: an ssh environment with a space in a value and HOME, to test its quoting.
    ("tests/tirebench_bringup/test_hosts.py", "/tm" + "p/profile with space.xml"),
    ("tests/tirebench_bringup/test_hosts.py", '"/ro' + 'ot"'),
    # The usage example of the device simulator: the pty link a user creates at run time.
    ("docs/hardware_protocol.md", "/tm" + "p/tirebench-dev"),
}
#: Benchmark results record the temporary run directories (tempfile.mkdtemp) of the runs.
_RECORDED_TEMPORARY_DIRECTORY = re.compile(r"/tm" + r"p/tmp[a-z0-9_]{8}\b")


def _allowed(path: str, line: str, match: re.Match[str]) -> bool:
    if any(path == allowed_path and text in line for allowed_path, text in ALLOWED):
        return True
    if path.startswith("bench/results/") and path.endswith(".json"):
        return bool(_RECORDED_TEMPORARY_DIRECTORY.match(line, match.start()))
    return False


def test_no_path_outside_the_repository() -> None:
    hits = []
    scanned = 0
    for path, text in repository_text_files():
        scanned += 1
        name = relative(path)
        for number, line in enumerate(text.splitlines(), 1):
            for what, pattern in FORBIDDEN.items():
                for match in pattern.finditer(line):
                    if not _allowed(name, line, match):
                        excerpt = line[max(0, match.start() - 40) : match.end() + 40].strip()
                        hits.append(f"  {name}:{number}: {what}: ...{excerpt}...")
    assert scanned > 100, f"only {scanned} text files found: is the checkout complete?"
    assert not hits, (
        f"{len(hits)} references to places outside the repository (a clone elsewhere does "
        "not have them; say what the thing is instead, or make the path relative to the "
        "repository):\n" + "\n".join(hits)
    )
