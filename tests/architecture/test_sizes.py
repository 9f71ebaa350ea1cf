"""No product module over 600 lines, no function over 100 (issue 27).

A module is one concept and a function one step a reader can hold at once; past these sizes
both stop being that.  Lines of a module are its physical lines; a function is counted from
its ``def`` to the end of its body (ast ``end_lineno - lineno + 1``: decorators excluded,
docstring and comments included), nested functions on their own as well as inside their
parent.
"""

from __future__ import annotations

import ast

from architecture.product_tree import product_python_files, relative

MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 100


def test_no_module_over_the_line_limit() -> None:
    files = product_python_files()
    assert files, "no product modules found"
    long_modules = []
    for path in files:
        lines = len(path.read_text(encoding="utf-8").splitlines())
        if lines > MAX_MODULE_LINES:
            long_modules.append(f"  {relative(path)}: {lines} lines")
    assert not long_modules, (
        f"{len(long_modules)} product modules over {MAX_MODULE_LINES} lines "
        "(split by concept, one concept per module):\n" + "\n".join(long_modules)
    )


def test_no_function_over_the_line_limit() -> None:
    long_functions = []
    for path in product_python_files():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long_functions.append(
                        f"  {relative(path)}:{node.lineno} {node.name}: {length} lines"
                    )
    assert not long_functions, (
        f"{len(long_functions)} product functions over {MAX_FUNCTION_LINES} lines "
        "(def to the end of the body):\n" + "\n".join(long_functions)
    )
