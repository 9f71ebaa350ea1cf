"""A small tmpfs for full-disk tests (root only): mounted in a temporary directory, then removed."""

from __future__ import annotations

import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


@contextmanager
def small_tmpfs(size: str) -> Iterator[Path]:
    """A tmpfs of ``size`` (mount's ``size=``, e.g. ``1m``, ``64k``); the test is skipped where
    it cannot be mounted."""
    directory = Path(tempfile.mkdtemp(prefix="tirebench-full-disk-"))
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(directory)],
        capture_output=True,
        text=True,
    )
    if mounted.returncode != 0:
        directory.rmdir()
        pytest.skip(
            f"cannot mount a {size} tmpfs here ({mounted.stderr.strip() or 'mount failed'}): "
            "the full-disk test needs root and tmpfs"
        )
    try:
        yield directory
    finally:
        subprocess.run(["umount", str(directory)], check=False)
        directory.rmdir()
