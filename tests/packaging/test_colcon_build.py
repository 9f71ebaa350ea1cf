"""The colcon route: colcon from PyPI builds the workspace against the pip ROS.

This stands in for a real Jazzy install (not available on these machines):
the same colcon-core / colcon-ros / colcon-cmake code a Jazzy user runs builds
tirebench_msgs (ament_cmake + rosidl) and the ament_python packages into
an install space in a temporary folder, and the packages, their messages and
their node executables are found there the way `ros2 run` finds them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tirebench_bringup.node_process import NodeProcess

REPO_ROOT = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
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
NODES = {
    "tirebench_plant": "plant_node",
    "tirebench_trajectory": "trajectory_node",
    "tirebench_control": "controller_node",
    "tirebench_bringup": "recorder_node",
}


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    colcon = VENV / "bin" / "colcon"
    assert colcon.is_file(), "colcon (colcon-common-extensions) is not installed in the venv"
    workspace = tmp_path_factory.mktemp("colcon_ws")
    # A workspace as a Jazzy user has it: the packages under src/.
    src = workspace / "src"
    src.mkdir()
    for package in PACKAGES:
        shutil.copytree(
            REPO_ROOT / package,
            src / package,
            ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"),
        )
    env = dict(
        os.environ,
        AMENT_PREFIX_PATH=str(VENV),
        CMAKE_PREFIX_PATH=str(VENV),
        PATH=f"{VENV / 'bin'}:{os.environ['PATH']}",
    )
    result = subprocess.run(
        [
            str(colcon),
            "--log-base",
            str(workspace / "log"),
            "build",
            "--base-paths",
            str(src),
            "--build-base",
            str(workspace / "build"),
            "--install-base",
            str(workspace / "install"),
            "--event-handlers",
            "console_direct-",
            "--cmake-args",
            f"-DPython3_EXECUTABLE={VENV / 'bin' / 'python'}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=workspace,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    for package in PACKAGES:
        assert f"Finished <<< {package}" in result.stdout + result.stderr
    return workspace / "install"


def install_env(install: Path, base: dict[str, str]) -> dict[str, str]:
    """The environment `source install/local_setup.bash` gives (read back from bash)."""
    script = f"source {install / 'local_setup.bash'} && env -0"
    result = subprocess.run(["bash", "-c", script], env=base, capture_output=True, timeout=60)
    assert result.returncode == 0, result.stderr.decode()
    pairs = (item.split("=", 1) for item in result.stdout.decode().split("\0") if "=" in item)
    return dict(pairs)


def test_packages_and_executables_in_the_install_space(colcon_install):
    for package in PACKAGES:
        prefix = colcon_install / package
        assert (
            prefix / "share" / "ament_index" / "resource_index" / "packages" / package
        ).is_file()
        assert (prefix / "share" / package / "package.xml").is_file()
    for package, executable in NODES.items():
        path = colcon_install / package / "lib" / package / executable
        assert path.is_file() and os.access(path, os.X_OK), path
        # setuptools' console script: its shebang is the interpreter colcon ran.
        assert path.read_text().splitlines()[0] == f"#!{VENV / 'bin' / 'python'}"
    assert not (colcon_install / "tirebench_plant" / "bin").exists()


@pytest.mark.ros
def test_install_space_resolves_and_runs(colcon_install, ros_env, graph, tmp_path):
    env = install_env(colcon_install, dict(ros_env, AMENT_PREFIX_PATH=str(VENV)))
    prefixes = env["AMENT_PREFIX_PATH"].split(":")
    for package in PACKAGES:
        assert str(colcon_install / package) in prefixes
    probe = subprocess.run(
        [
            str(VENV / "bin" / "python"),
            "-c",
            "import tirebench_msgs.msg as m, tirebench_plant, rclpy.serialization as s;"
            "from ament_index_python.packages import get_package_prefix as p;"
            "print(m.__file__); print(tirebench_plant.__file__); print(p('tirebench_plant'));"
            "print(len(s.serialize_message(m.PlantState(step=3))))",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert probe.returncode == 0, probe.stderr
    msgs_file, plant_file, plant_prefix, size = probe.stdout.split()
    assert msgs_file.startswith(str(colcon_install / "tirebench_msgs"))
    assert plant_file.startswith(str(colcon_install / "tirebench_plant"))
    assert plant_prefix == str(colcon_install / "tirebench_plant")
    assert int(size) > 100
    # The colcon-installed node starts and joins the graph.
    executable = colcon_install / "tirebench_plant" / "lib" / "tirebench_plant" / "plant_node"
    process = NodeProcess.start("plant_node", [str(executable)], tmp_path / "plant.log", env=env)
    try:
        assert graph.wait_for(
            lambda: "/tirebench/plant" in graph.node_names() or not process.is_running(), timeout=30
        )
        assert process.is_running(), process.log_text()
    finally:
        process.stop()
