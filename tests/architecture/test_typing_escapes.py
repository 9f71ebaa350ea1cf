"""The product's escapes from the type checker stay few and explained (issue 27).

``Any`` switches mypy off for a value, ``cast(...)`` asserts a type mypy cannot check and
``# type: ignore`` silences it.  Each hides a mistake mypy would otherwise report, so:

- fewer than 20 ``Any`` in the whole product (the name in code, not in import statements),
  each on a line whose comment says why no real type fits (an untyped third-party API, ...);
- no more ``cast(`` and ``# type: ignore`` than the base of issue 27 had: replacing an
  ``Any`` by one of them moves the hole instead of closing it.

The counts are printed (``pytest -s``) so a change shows its effect.
"""

from __future__ import annotations

import functools
import re
import tokenize

from architecture.product_tree import product_python_files, relative, source_tokens

#: ``Any`` in the product must stay below this.
ANY_LIMIT = 20
#: ``cast(`` calls and ``# type: ignore`` comments in the product as they are now: a new one
#: needs a reason good enough to raise the ceiling in the same change.
CAST_CEILING = 5
TYPE_IGNORE_CEILING = 8

_TYPE_IGNORE = re.compile(r"#\s*type:\s*ignore")
#: Tool directives that are not an explanation.
_DIRECTIVES = re.compile(r"(noqa(:\s*[A-Z]+[0-9]+(,\s*[A-Z]+[0-9]+)*)?|type:\s*\S+|pragma:\s*\S+)")
_MIN_WORDS_OF_REASON = 3


def _reason_words(comment: str) -> int:
    prose = _DIRECTIVES.sub(" ", comment.lstrip("#"))
    return len(re.findall(r"[A-Za-z]{2,}", prose))


@functools.cache
def _escapes() -> tuple[list[str], list[str], list[str], list[str]]:
    """(every Any, the Any without a reason, every cast(, every type: ignore) as path:line."""
    anys: list[str] = []
    unexplained: list[str] = []
    casts: list[str] = []
    ignores: list[str] = []
    for path in product_python_files():
        source = source_tokens(path)
        tokens = source.tokens
        for index, token in enumerate(tokens):
            line = token.start[0]
            where = f"{relative(path)}:{line}"
            if token.type == tokenize.NAME and token.string == "Any":
                if line in source.import_lines:
                    continue
                anys.append(where)
                comment = source.comment_lines.get(line, "")
                if _reason_words(comment) < _MIN_WORDS_OF_REASON:
                    unexplained.append(where)
            elif (
                token.type == tokenize.NAME
                and token.string == "cast"
                and index + 1 < len(tokens)
                and tokens[index + 1].string == "("
            ):
                casts.append(where)
            elif token.type == tokenize.COMMENT and _TYPE_IGNORE.search(token.string):
                ignores.append(where)
    return anys, unexplained, casts, ignores


def test_any_is_rare_and_explained() -> None:
    anys, unexplained, _, _ = _escapes()
    print(f"Any in the product: {len(anys)} (limit: fewer than {ANY_LIMIT})")
    problems = []
    if len(anys) >= ANY_LIMIT:
        problems.append(
            f"{len(anys)} Any in the product, the limit is fewer than {ANY_LIMIT} "
            "(use Protocols, TypedDicts, unions, object + narrowing, generics):\n"
            + "\n".join(f"  {where}" for where in anys)
        )
    if unexplained:
        problems.append(
            f"{len(unexplained)} Any without a comment on its line saying why no real type "
            "fits:\n" + "\n".join(f"  {where}" for where in unexplained)
        )
    assert not problems, "\n".join(problems)


def test_casts_and_type_ignores_do_not_increase() -> None:
    _, _, casts, ignores = _escapes()
    print(
        f"cast( in the product: {len(casts)} (ceiling {CAST_CEILING}); "
        f"# type: ignore: {len(ignores)} (ceiling {TYPE_IGNORE_CEILING})"
    )
    problems = []
    if len(casts) > CAST_CEILING:
        problems.append(
            f"{len(casts)} cast( calls, ceiling {CAST_CEILING}:\n"
            + "\n".join(f"  {where}" for where in casts)
        )
    if len(ignores) > TYPE_IGNORE_CEILING:
        problems.append(
            f"{len(ignores)} '# type: ignore' comments, ceiling {TYPE_IGNORE_CEILING}:\n"
            + "\n".join(f"  {where}" for where in ignores)
        )
    assert not problems, "\n".join(problems)
