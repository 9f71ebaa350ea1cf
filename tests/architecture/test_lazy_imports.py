"""Every lazy import of the product says why it is lazy (issue 27).

ruff's PLC0415 (ruff.toml) refuses an import inside a function in the product packages unless
its line carries ``# noqa: PLC0415``.  The exception is for imports whose laziness is the
point — a heavy or optional library (matplotlib, pandas, dask, rclpy in a command that must
start fast or run without it) — and the comment is where a reader learns which, so ruff's
``noqa`` alone is not enough: the same comment must give the reason, e.g.
``# noqa: PLC0415 — matplotlib only for --figures``.
"""

from __future__ import annotations

import re
import tokenize

from architecture.product_tree import product_python_files, relative, source_tokens

_LAZY_IMPORT_NOQA = re.compile(r"#\s*noqa:[^#]*\bPLC0415\b")
_NOQA = re.compile(r"noqa:\s*[A-Z]+[0-9]+(\s*,\s*[A-Z]+[0-9]+)*")
_MIN_WORDS_OF_REASON = 2


def test_every_lazy_import_gives_its_reason() -> None:
    unexplained = []
    lazy = 0
    for path in product_python_files():
        for token in source_tokens(path).tokens:
            if token.type != tokenize.COMMENT or not _LAZY_IMPORT_NOQA.search(token.string):
                continue
            lazy += 1
            reason = _NOQA.sub(" ", token.string.lstrip("#"))
            if len(re.findall(r"[A-Za-z]{2,}", reason)) < _MIN_WORDS_OF_REASON:
                unexplained.append(f"  {relative(path)}:{token.start[0]}: {token.string}")
    print(f"lazy imports with '# noqa: PLC0415' in the product: {lazy}")
    assert not unexplained, (
        f"{len(unexplained)} lazy imports without a reason (write "
        "'# noqa: PLC0415 — <why lazy>'):\n" + "\n".join(unexplained)
    )
