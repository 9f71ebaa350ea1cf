"""docs/observer_robustness.md is what its generator prints (issue 19).

Cheap by design: the document's rows are checked for completeness and order
against the generator's case list, and one row is regenerated (one 10 s run)
and must appear verbatim.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tirebench_control import observer_robustness as robustness

DOC = Path(__file__).resolve().parents[2] / "docs" / "observer_robustness.md"
#: A row of a mismatch case with the model copy: one run, not the cheapest to get right by accident.
REGENERATED = "σ1 +20%/model copy"


def _table_rows(text: str) -> list[str]:
    return [
        line
        for line in text.splitlines()
        if line.startswith("| ") and not line.startswith("| case |") and " | " in line
    ]


def test_document_lists_every_case_and_variant_in_order() -> None:
    rows = _table_rows(DOC.read_text(encoding="utf-8"))
    labels = [tuple(cell.strip() for cell in row.split("|")[1:3]) for row in rows]
    assert labels == [(case.name, variant.name) for case, variant in robustness.all_pairs()]


def test_a_regenerated_row_equals_the_document() -> None:
    case, variant = robustness.find_pair(REGENERATED)
    (row,) = robustness.run_rows([(case, variant)], workers=1)
    assert row.markdown() in DOC.read_text(encoding="utf-8").splitlines()


def test_unknown_row_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert robustness.main(["--rows", "nominal/kalman"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err.startswith("observer_robustness: no row 'nominal/kalman'; rows: nominal/none")
        and "\n" not in err
    )
