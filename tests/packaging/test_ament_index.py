"""The pip-installed packages are visible to the ament index and to `ros2 run`."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

from tirebench_bringup.node_process import NodeProcess, find_executable

PACKAGES = (
    "tirebench_msgs",
    "tirebench_bag",
    "tirebench_plant",
    "tirebench_node",
    "tirebench_trajectory",
    "tirebench_control",
    "tirebench_bringup",
    "tirebench_identification",
)
# package -> ROS node executables (ros2 run <package> <executable>)
NODES = {
    "tirebench_plant": ["plant_node", "driver_node"],
    "tirebench_trajectory": ["trajectory_node"],
    "tirebench_control": ["controller_node"],
    "tirebench_bringup": ["recorder_node", "live_view_node"],
}
VENV = Path(sys.prefix)


def test_every_package_is_in_the_ament_index():
    prefixes = get_packages_with_prefixes()
    for package in PACKAGES:
        assert package in prefixes, f"{package} missing from the ament index"
        assert Path(prefixes[package]).resolve() == VENV.resolve()
        share = Path(get_package_share_directory(package))
        assert (share / "package.xml").is_file()
        assert f"<name>{package}</name>" in (share / "package.xml").read_text()


def test_only_declared_executables_are_installed():
    for package, executables in NODES.items():
        installed = sorted(p.name for p in (VENV / "lib" / package).iterdir())
        expected = sorted(executables + (["tirebench"] if package == "tirebench_bringup" else []))
        assert installed == expected


@pytest.fixture
def poisoned_path(tmp_path: Path) -> str:
    """A PATH whose python/python3 are impostors that fail loudly."""
    fake_bin = tmp_path / "fake-bin"
    fake_bin.mkdir()
    for name in ("python", "python3", "python3.11"):
        impostor = fake_bin / name
        impostor.write_text("#!/bin/sh\necho 'wrong interpreter' >&2\nexit 97\n")
        impostor.chmod(0o755)
    return f"{fake_bin}:/usr/bin:/bin"


@pytest.mark.ros
@pytest.mark.parametrize("package,executable", [(p, e) for p, exes in NODES.items() for e in exes])
def test_node_executable_runs_the_venv_interpreter(
    package, executable, poisoned_path, ros_env, graph, tmp_path
):
    path = find_executable(package, executable)
    assert path == VENV / "lib" / package / executable
    env = dict(ros_env, PATH=poisoned_path)
    env.pop("VIRTUAL_ENV", None)
    # cwd: a node that writes files by default (the recorder's bag) writes them here.
    process = NodeProcess.start(
        executable, [str(path)], tmp_path / f"{executable}.log", env=env, cwd=tmp_path
    )
    try:
        assert graph.wait_for(
            lambda: (
                any(
                    name.endswith("/" + executable.removesuffix("_node"))
                    or name.endswith("/" + executable)
                    for name in graph.node_names()
                )
                or not process.is_running()
            ),
            timeout=30,
        )
        assert process.is_running(), process.log_text()
        interpreter = Path(os.readlink(f"/proc/{process.process.pid}/exe"))
        cmdline = Path(f"/proc/{process.process.pid}/cmdline").read_bytes().split(b"\0")
        assert Path(os.path.normpath(cmdline[0].decode())) == VENV / "bin" / "python"
        assert interpreter == (VENV / "bin" / "python").resolve()
    finally:
        process.stop()
    assert "wrong interpreter" not in process.log_text()


def test_tirebench_command_runs_with_a_poisoned_path(poisoned_path):
    path = find_executable("tirebench_bringup", "tirebench")
    result = subprocess.run(
        [str(path), "--help"],
        capture_output=True,
        text=True,
        env={"PATH": poisoned_path, "HOME": os.environ.get("HOME", "/")},
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "usage: tirebench" in result.stdout
