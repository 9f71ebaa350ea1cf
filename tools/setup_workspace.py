"""Set up the tirebench workspace: venv, ROS wheels, interface build, packages.

Run with the machine's Python 3.11 (the ROS Jazzy wheels are cp311):

    python3 tools/setup_workspace.py [--venv DIR]

Both README commands call this first.  Each step is idempotent and skipped
when its inputs have not changed since it last succeeded (a content hash of
the inputs is kept in ``<venv>/.tirebench-setup/``), so a second run with
nothing changed rebuilds nothing and leaves the venv's files untouched.

Steps:
    prerequisites   Python 3.11, cmake, a C and a C++ compiler, make
    venv            create the virtual environment
    wheels          pip install requirements/venv.lock (pinned ROS + libraries)
    cmake-paths     point the wheels' exported CMake targets at this machine's
                    Python headers and numpy (they name the wheel builder's
                    /opt/python/cp311-cp311, which does not exist here)
    messages        cmake configure/build/install tirebench_msgs into the venv
    packages        pip install the ament_python packages (not editable:
                    editable installs drop the data files ``ros2 run`` needs)

A failing step stops the run with ``setup failed at step '<name>'`` and the
reason, with the tail of the failing command's log.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from collections.abc import Iterable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK_FILE = ROOT / "requirements" / "venv.lock"
MESSAGE_PACKAGE = ROOT / "tirebench_msgs"
PYTHON_PACKAGES = (
    "tirebench_bag",
    "tirebench_params",
    "tirebench_model",
    "tirebench_hardware",
    "tirebench_node",
    "tirebench_plant",
    "tirebench_trajectory",
    "tirebench_control",
    "tirebench_bringup",
    "tirebench_identification",
)
REQUIRED_PYTHON = (3, 11)

# What the wheels' CMake exports name, and what it must become here.
WHEEL_BUILDER_PYTHON_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
WHEEL_BUILDER_NUMPY_INCLUDE = (
    "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
)

_IGNORED_SOURCE_PARTS = {"build", "__pycache__", ".pytest_cache"}


class SetupError(RuntimeError):
    """A step failed; the message says why."""


def say(message: str) -> None:
    print(f"[setup] {message}", flush=True)


def run(
    command: Sequence[str | os.PathLike[str]],
    log: Path,
    env: dict[str, str] | None = None,
    cwd: Path | None = None,
) -> None:
    """Run a command, appending its output to ``log``; raise SetupError on failure."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as out:
        out.write(f"$ {' '.join(map(str, command))}\n")
        out.flush()
        try:
            result = subprocess.run(
                [str(c) for c in command],
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=cwd,
                check=False,
            )
        except FileNotFoundError as error:
            raise SetupError(f"cannot run {command[0]}: {error}") from error
    if result.returncode != 0:
        tail = "\n".join(log.read_text(errors="replace").splitlines()[-25:])
        raise SetupError(
            f"`{' '.join(map(str, command))}` exited with {result.returncode}; "
            f"last lines of {log}:\n{tail}"
        )


def tree_hash(paths: Iterable[Path], extra: str = "") -> str:
    """Content hash of files (recursively) under ``paths``, build products excluded."""
    digest = hashlib.sha256(extra.encode())
    for base in paths:
        files = (
            [base]
            if base.is_file()
            else sorted(
                p
                for p in base.rglob("*")
                if p.is_file()
                and not _IGNORED_SOURCE_PARTS.intersection(p.relative_to(base).parts)
                and not any(part.endswith(".egg-info") for part in p.relative_to(base).parts)
                and p.suffix != ".pyc"
            )
        )
        for file in files:
            digest.update(str(file.relative_to(ROOT)).encode())
            digest.update(b"\0")
            digest.update(file.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


class Workspace:
    def __init__(self, venv: Path) -> None:
        self.venv = venv
        self.python = venv / "bin" / "python"
        self.state_dir = venv / ".tirebench-setup"
        self.log_dir = ROOT / "build" / "setup-logs"
        self.build_dir = ROOT / "build" / "tirebench_msgs"

    # -- stamps ----------------------------------------------------------
    def _stamp(self, step: str) -> Path:
        return self.state_dir / f"{step}.sha256"

    def up_to_date(self, step: str, digest: str) -> bool:
        stamp = self._stamp(step)
        return stamp.is_file() and stamp.read_text().strip() == digest

    def mark_done(self, step: str, digest: str) -> None:
        self.state_dir.mkdir(parents=True, exist_ok=True)
        self._stamp(step).write_text(digest + "\n")

    def venv_env(self) -> dict[str, str]:
        env = dict(os.environ)
        env.pop("PYTHONPATH", None)
        env["VIRTUAL_ENV"] = str(self.venv)
        env["PATH"] = f"{self.venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
        env["AMENT_PREFIX_PATH"] = str(self.venv)
        env["CMAKE_PREFIX_PATH"] = str(self.venv)
        env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
        return env

    # -- steps -----------------------------------------------------------
    def check_prerequisites(self) -> None:
        if sys.version_info[:2] != REQUIRED_PYTHON:
            raise SetupError(
                f"this is Python {sys.version.split()[0]} ({sys.executable}); the ROS 2 Jazzy "
                f"wheels need CPython {REQUIRED_PYTHON[0]}.{REQUIRED_PYTHON[1]}: run this script "
                f"with python3.{REQUIRED_PYTHON[1]}"
            )
        missing = [tool for tool in ("cmake", "make") if shutil.which(tool) is None]
        if not any(shutil.which(cc) for cc in ("cc", "gcc", "clang")):
            missing.append("a C compiler (cc/gcc/clang)")
        if not any(shutil.which(cxx) for cxx in ("c++", "g++", "clang++")):
            missing.append("a C++ compiler (c++/g++/clang++)")
        if missing:
            raise SetupError(
                "missing build tools: "
                + ", ".join(missing)
                + " (rosidl generates C/C++ type support for tirebench_msgs); on Debian: "
                "apt-get install cmake build-essential"
            )
        say(f"prerequisites: Python {sys.version.split()[0]}, cmake, C/C++ compilers found")

    def create_venv(self) -> None:
        if self.python.exists():
            say(f"venv: {self.venv} exists")
            return
        say(f"venv: creating {self.venv}")
        run([sys.executable, "-m", "venv", self.venv], self.log_dir / "venv.log")

    def install_wheels(self) -> None:
        digest = tree_hash([LOCK_FILE], extra=sys.version)
        if self.up_to_date("wheels", digest):
            say("wheels: requirements/venv.lock unchanged, nothing to install")
            return
        say("wheels: installing requirements/venv.lock (ROS 2 Jazzy wheels and libraries)")
        run(
            [self.python, "-m", "pip", "install", "--quiet", "-r", LOCK_FILE],
            self.log_dir / "wheels.log",
            env=self.venv_env(),
        )
        self.mark_done("wheels", digest)

    def fix_cmake_paths(self) -> None:
        python_include = sysconfig.get_paths()["include"]
        numpy_include = subprocess.run(
            [self.python, "-c", "import numpy; print(numpy.get_include())"],
            capture_output=True,
            text=True,
            check=False,
            env=self.venv_env(),
        )
        if numpy_include.returncode != 0:
            raise SetupError(f"numpy is not importable in the venv: {numpy_include.stderr.strip()}")
        replacements = {
            # The longer path first: it contains the other's prefix.
            WHEEL_BUILDER_NUMPY_INCLUDE: numpy_include.stdout.strip(),
            WHEEL_BUILDER_PYTHON_INCLUDE: python_include,
        }
        changed = []
        for cmake_file in sorted((self.venv / "share").glob("*/cmake/*.cmake")):
            text = cmake_file.read_text()
            fixed = text
            for old, new in replacements.items():
                fixed = fixed.replace(old, new)
            if fixed != text:
                cmake_file.write_text(fixed)
                changed.append(cmake_file)
        if changed:
            say(
                f"cmake-paths: rewrote {len(changed)} exported CMake files of the ROS wheels: "
                f"{WHEEL_BUILDER_PYTHON_INCLUDE} -> {python_include}, "
                f"{WHEEL_BUILDER_NUMPY_INCLUDE} -> {replacements[WHEEL_BUILDER_NUMPY_INCLUDE]}"
            )
        else:
            say("cmake-paths: the wheels' CMake exports already point at this machine")

    def build_messages(self) -> None:
        digest = tree_hash([MESSAGE_PACKAGE], extra=self.up_to_date_token("wheels"))
        installed = self.venv / "share" / "tirebench_msgs" / "package.xml"
        if installed.is_file() and self.up_to_date("messages", digest):
            say("messages: tirebench_msgs unchanged, nothing to build")
            return
        say("messages: building tirebench_msgs with rosidl into the venv")
        log = self.log_dir / "messages.log"
        log.unlink(missing_ok=True)
        env = self.venv_env()
        run(
            [
                "cmake",
                "-S",
                MESSAGE_PACKAGE,
                "-B",
                self.build_dir,
                f"-DCMAKE_PREFIX_PATH={self.venv}",
                f"-DCMAKE_INSTALL_PREFIX={self.venv}",
                f"-DPython3_EXECUTABLE={self.python}",
                "-DBUILD_TESTING=OFF",
            ],
            log,
            env=env,
        )
        run(
            ["cmake", "--build", self.build_dir, "--parallel", str(os.cpu_count() or 2)],
            log,
            env=env,
        )
        run(["cmake", "--install", self.build_dir], log, env=env)
        self.mark_done("messages", digest)

    def up_to_date_token(self, step: str) -> str:
        stamp = self._stamp(step)
        return stamp.read_text().strip() if stamp.is_file() else ""

    def install_packages(self) -> None:
        sources = [ROOT / name for name in PYTHON_PACKAGES]
        digest = tree_hash(sources, extra=self.up_to_date_token("messages"))
        if self.up_to_date("packages", digest):
            say("packages: " + ", ".join(PYTHON_PACKAGES) + " unchanged, nothing to install")
            return
        say("packages: installing " + ", ".join(PYTHON_PACKAGES))
        for source in sources:
            # setuptools builds in-tree; a stale build/ would ship deleted modules.
            shutil.rmtree(source / "build", ignore_errors=True)
            for egg_info in source.glob("*.egg-info"):
                shutil.rmtree(egg_info, ignore_errors=True)
        log = self.log_dir / "packages.log"
        log.unlink(missing_ok=True)
        run(
            [
                self.python,
                "-m",
                "pip",
                "install",
                "--quiet",
                "--no-deps",
                "--no-build-isolation",
                "--force-reinstall",
                *sources,
            ],
            log,
            env=self.venv_env(),
        )
        for source in sources:
            shutil.rmtree(source / "build", ignore_errors=True)
        self.mark_done("packages", digest)


STEPS = (
    ("prerequisites", Workspace.check_prerequisites),
    ("venv", Workspace.create_venv),
    ("wheels", Workspace.install_wheels),
    ("cmake-paths", Workspace.fix_cmake_paths),
    ("messages", Workspace.build_messages),
    ("packages", Workspace.install_packages),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--venv",
        type=Path,
        default=ROOT / ".venv",
        help="virtual environment to create or update (default: .venv)",
    )
    args = parser.parse_args(argv)
    workspace = Workspace(args.venv.resolve())
    for name, step in STEPS:
        try:
            step(workspace)
        except SetupError as error:
            print(f"[setup] setup failed at step '{name}': {error}", file=sys.stderr, flush=True)
            return 1
    say(f"ready: source tools/env.sh (venv {workspace.venv})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
