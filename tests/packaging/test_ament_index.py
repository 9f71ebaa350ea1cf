"""The pip-installed packages are visible to the ament index and to `ros2 run`."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

from tirebench_bringup.node_process import NodeProcess, find_executable

PACKAGES = (
    "tirebench_msgs",
    "tirebench_bag",
    "tirebench_params",
    "tirebench_model",
    "tirebench_hardware",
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


@pytest.fixture(scope="module")
def poisoned_path(tmp_path_factory) -> str:
    """A PATH whose python/python3 are impostors that fail loudly."""
    fake_bin = tmp_path_factory.mktemp("fake-bin")
    for name in ("python", "python3", "python3.11"):
        impostor = fake_bin / name
        impostor.write_text("#!/bin/sh\necho 'wrong interpreter' >&2\nexit 97\n")
        impostor.chmod(0o755)
    return f"{fake_bin}:/usr/bin:/bin"


EXECUTABLES = [(p, e) for p, exes in NODES.items() for e in exes]


@dataclass
class Started:
    """What one node executable did when started with the poisoned PATH."""

    path: Path
    joined: bool  # its node showed in the graph
    running: bool  # still running once every node had joined (or the wait ended)
    interpreter: Path | None  # /proc/PID/exe while it ran
    argv0: Path | None  # /proc/PID/cmdline[0] while it ran, normalised
    log: str


@pytest.fixture(scope="module")
def started_executables(poisoned_path, ros_env, tmp_path_factory) -> dict[str, Started]:
    """Every node executable started at once with the poisoned PATH (module scope: one by one,
    each node's start-up was seconds in turn); what each did is then asserted per executable."""
    from tirebench_bringup.graph import GraphObserver

    env = dict(ros_env, PATH=poisoned_path)
    env.pop("VIRTUAL_ENV", None)
    processes: dict[str, tuple[Path, NodeProcess]] = {}

    def joined(executable: str, names: list[str]) -> bool:
        return any(
            name.endswith("/" + executable.removesuffix("_node")) or name.endswith("/" + executable)
            for name in names
        )

    started: dict[str, Started] = {}
    with GraphObserver("ament_index_probe") as graph:
        try:
            for package, executable in EXECUTABLES:
                path = find_executable(package, executable)
                # cwd: a node that writes files by default (the recorder's bag) writes them here.
                cwd = tmp_path_factory.mktemp(executable)
                process = NodeProcess.start(
                    executable, [str(path)], cwd / f"{executable}.log", env=env, cwd=cwd
                )
                processes[executable] = (path, process)
            graph.wait_for(
                lambda: all(
                    joined(executable, graph.node_names()) or not process.is_running()
                    for executable, (_path, process) in processes.items()
                ),
                timeout=60,
            )
            names = graph.node_names()
            for executable, (path, process) in processes.items():
                running = process.is_running()
                interpreter = argv0 = None
                if running:
                    pid = process.process.pid
                    interpreter = Path(os.readlink(f"/proc/{pid}/exe"))
                    cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                    argv0 = Path(os.path.normpath(cmdline[0].decode()))
                started[executable] = Started(
                    path, joined(executable, names), running, interpreter, argv0, ""
                )
        finally:
            for _path, process in reversed(list(processes.values())):
                process.stop()
    for executable, (_path, process) in processes.items():
        if executable in started:
            started[executable].log = process.log_text()
    return started


@pytest.mark.ros
@pytest.mark.parametrize("package,executable", EXECUTABLES)
def test_node_executable_runs_the_venv_interpreter(package, executable, started_executables):
    started = started_executables[executable]
    assert started.path == VENV / "lib" / package / executable
    assert started.joined and started.running, started.log
    assert started.argv0 == VENV / "bin" / "python"
    assert started.interpreter == (VENV / "bin" / "python").resolve()
    assert "wrong interpreter" not in started.log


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
