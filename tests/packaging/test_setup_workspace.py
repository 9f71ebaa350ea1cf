"""tools/setup_workspace.py: idempotent, and a broken step names itself."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
SETUP = REPO_ROOT / "tools" / "setup_workspace.py"
VENV = Path(sys.prefix)
BASE_PYTHON = Path(sys._base_executable)  # the interpreter the venv was made from


def snapshot(root: Path) -> dict[str, tuple[int, int]]:
    """(mtime_ns, size) of every file and folder under ``root``."""
    entries = {}
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        for name in dirnames + filenames:
            path = Path(dirpath, name)
            stat = path.lstat()
            entries[str(path.relative_to(root))] = (stat.st_mtime_ns, stat.st_size)
    return entries


def run_setup(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BASE_PYTHON), str(SETUP), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
        cwd=REPO_ROOT,
    )


def test_second_run_changes_nothing():
    # The suite runs right after setup; one more run brings everything up to date
    # (e.g. when a developer edited sources), the next must be a no-op.
    first = run_setup("--venv", str(VENV))
    assert first.returncode == 0, first.stderr
    before = snapshot(VENV)
    build_before = snapshot(REPO_ROOT / "build" / "tirebench_msgs")
    second = run_setup("--venv", str(VENV))
    assert second.returncode == 0, second.stderr
    assert snapshot(VENV) == before
    assert snapshot(REPO_ROOT / "build" / "tirebench_msgs") == build_before
    for step in ("wheels", "messages", "packages"):
        assert f"[setup] {step}:" in second.stdout
    assert "nothing to install" in second.stdout and "nothing to build" in second.stdout
    assert "installing" not in second.stdout.replace("nothing to install", "")


def _path_with(tmp_path: Path, tools: list[str]) -> str:
    """A PATH holding only links to the named tools of this machine."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in tools:
        for directory in os.environ["PATH"].split(os.pathsep):
            candidate = Path(directory, tool)
            if candidate.is_file() and os.access(candidate, os.X_OK):
                (bin_dir / tool).symlink_to(candidate)
                break
    return str(bin_dir)


def test_missing_compiler_fails_naming_the_step(tmp_path):
    env = dict(os.environ, PATH=_path_with(tmp_path, ["cmake", "make"]))
    result = run_setup("--venv", str(tmp_path / "venv"), env=env)
    assert result.returncode == 1
    assert "setup failed at step 'prerequisites'" in result.stderr
    assert "a C compiler" in result.stderr and "a C++ compiler" in result.stderr
    assert "cmake," not in result.stderr  # cmake was there: only the compilers are named
    assert not (tmp_path / "venv").exists()


def test_missing_cmake_fails_naming_it(tmp_path):
    env = dict(os.environ, PATH=_path_with(tmp_path, ["make", "cc", "c++"]))
    result = run_setup("--venv", str(tmp_path / "venv"), env=env)
    assert result.returncode == 1
    assert "setup failed at step 'prerequisites'" in result.stderr
    assert "missing build tools: cmake" in result.stderr
