"""The bag fault corpus of ``tools/`` (``bag_fault_corpus.py`` and its runner's checks) for the
tests: tools/ is no package, so the script is loaded from its file, once."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

CORPUS_SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "bag_fault_corpus.py"


def corpus_module() -> ModuleType:
    """``tools/bag_fault_corpus.py`` as a module (its runner is its ``_run``)."""
    if "bag_fault_corpus" not in sys.modules:
        spec = importlib.util.spec_from_file_location("bag_fault_corpus", CORPUS_SCRIPT)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclasses look their module up
        spec.loader.exec_module(module)
    return sys.modules["bag_fault_corpus"]
