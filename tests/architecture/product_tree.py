"""Where the product is in this checkout: its Python packages and its text files.

The architecture tests read the source tree, not the installed packages, so they judge what
is about to be committed.  The product's Python packages are the ament_python packages at the
repository root (a directory with a ``setup.py`` holding a package of its own name);
``tirebench_msgs`` is a rosidl package and has no Python source here.
"""

from __future__ import annotations

import ast
import io
import tokenize
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]

#: What is not the product: version control, the venv, build and run outputs, tool caches
#: (the directories .gitignore names, and the caches the tools write).
EXCLUDED_DIRECTORIES = frozenset(
    {
        ".git",
        ".venv",
        "build",
        "install",
        "log",
        "runs",
        "__pycache__",
        ".pytest_cache",
        ".mypy_cache",
        ".ruff_cache",
        ".import_linter_cache",
        ".hypothesis",  # Hypothesis's cache: constants it collected, with their files' paths
    }
)


def package_names() -> tuple[str, ...]:
    """The product's Python packages (top-level import names), sorted."""
    return tuple(
        sorted(
            setup.parent.name
            for setup in REPO_ROOT.glob("tirebench_*/setup.py")
            if (setup.parent / setup.parent.name / "__init__.py").is_file()
        )
    )


def package_source_roots() -> tuple[Path, ...]:
    """The directories to put on sys.path to import the packages from this checkout."""
    return tuple(REPO_ROOT / name for name in package_names())


def product_python_files() -> list[Path]:
    """Every module of the product packages: ``tirebench_*/tirebench_*/**.py``."""
    files: list[Path] = []
    for name in package_names():
        files += (REPO_ROOT / name / name).rglob("*.py")
    return sorted(path for path in files if not _excluded(path))


def repository_text_files() -> Iterator[tuple[Path, str]]:
    """(path, text) of every UTF-8 text file of the checkout outside EXCLUDED_DIRECTORIES."""
    for path in sorted(REPO_ROOT.rglob("*")):
        if not path.is_file() or _excluded(path):
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (figures, bags) or unreadable: not text to grep
        if "\x00" in text:
            continue
        yield path, text


def relative(path: Path) -> str:
    return path.relative_to(REPO_ROOT).as_posix()


def _excluded(path: Path) -> bool:
    parts = path.relative_to(REPO_ROOT).parts
    return any(part in EXCLUDED_DIRECTORIES or part.endswith(".egg-info") for part in parts)


@dataclass(frozen=True)
class SourceTokens:
    """One module's tokens, with the lines that carry a comment and those of import statements."""

    tokens: list[tokenize.TokenInfo]
    comment_lines: dict[int, str]
    import_lines: frozenset[int]


def source_tokens(path: Path) -> SourceTokens:
    text = path.read_text(encoding="utf-8")
    tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    comments = {t.start[0]: t.string for t in tokens if t.type == tokenize.COMMENT}
    imports: set[int] = set()
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if isinstance(node, ast.Import | ast.ImportFrom):
            imports.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    return SourceTokens(tokens, comments, frozenset(imports))
