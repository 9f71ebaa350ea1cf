"""Every ``docs/model.md §N`` citation in the repository names a section docs/model.md has.

Docstrings and comments cite the specification as ``docs/model.md §4`` (also ``§5.1``,
lists ``§4, §7`` / ``§3/§7`` and ranges ``§1–§3``), and a citation may be wrapped onto the
next line of a comment or a string.  The sections are docs/model.md's headings that start
with ``§N`` or ``§N.M``.  A citation of a section that does not exist sends the reader
nowhere, so each is named with its file and line.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from architecture.product_tree import REPO_ROOT, relative, repository_text_files

MODEL = REPO_ROOT / "docs" / "model.md"

_HEADING = re.compile(r"^#{1,6}\s+§(?P<number>\d+(?:\.\d+)*)(?![\d.]*\d)", re.MULTILINE)
_NUMBER = r"\d+(?:\.\d+)*"
#: "docs/model.md", then what may stand between it and the first § when a citation is wrapped
#: (spaces, a line break, comment leaders, the quotes of concatenated strings), then the list:
#: more sections after "," "/" "and" (each with its §), a range's end after a dash.
_CITATION = re.compile(
    rf"docs/model\.md[\s#:\"'*]*(?P<list>§{_NUMBER}"
    rf"(?:\s*(?:,|/|and)\s*§{_NUMBER}|\s*[–-]\s*§?{_NUMBER})*)"
)
_ITEM = re.compile(r"(?P<first>\d+(?:\.\d+)*)(?:\s*[–-]\s*§?(?P<last>\d+(?:\.\d+)*))?")


def model_sections() -> set[str]:
    return set(_HEADING.findall(MODEL.read_text(encoding="utf-8")))


def cited_sections(text: str) -> Iterator[tuple[int, str]]:
    """(line, section) for every section a citation in ``text`` names; ranges expanded."""
    for citation in _CITATION.finditer(text):
        line = text.count("\n", 0, citation.start()) + 1
        for item in _ITEM.finditer(citation.group("list").replace("§", "")):
            first, last = item.group("first"), item.group("last")
            if last is None:
                yield line, first
            elif first.isdigit() and last.isdigit():
                yield from ((line, str(n)) for n in range(int(first), int(last) + 1))
            else:
                yield from ((line, first), (line, last))


def test_docs_model_has_numbered_sections() -> None:
    sections = model_sections()
    assert {"1", "2", "3", "4", "5", "5.1", "6", "7"} <= sections, sorted(sections)


def test_every_citation_names_an_existing_section() -> None:
    sections = model_sections()
    missing = []
    citations = 0
    for path, text in repository_text_files():
        for line, section in cited_sections(text):
            citations += 1
            if section not in sections:
                missing.append(f"  {relative(path)}:{line}: docs/model.md §{section}")
    # The repository cites the spec a few hundred times; far fewer means the pattern broke.
    assert citations > 100, f"only {citations} docs/model.md citations found"
    assert not missing, (
        f"{len(missing)} citations of sections docs/model.md does not have (its sections: "
        f"{', '.join('§' + s for s in sorted(sections))}):\n" + "\n".join(missing)
    )


def test_the_citation_pattern_reads_the_forms_in_use() -> None:
    text = (
        "see docs/model.md §4, §7 and docs/model.md §1–§3; docs/model.md §3/§7 value\n"
        "# wrapped (docs/model.md\n# §5.1). Ends a sentence: docs/model.md §2.\n"
        '"copy, docs/model.md "\n    "§6 figures" docs/model.md, no section\n'
    )
    assert list(cited_sections(text)) == [
        (1, "4"),
        (1, "7"),
        (1, "1"),
        (1, "2"),
        (1, "3"),
        (1, "3"),
        (1, "7"),
        (2, "5.1"),
        (3, "2"),
        (4, "6"),
    ]
