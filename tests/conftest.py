"""Fixtures for the whole test suite: an isolated ROS graph per test session.

Every ROS process a test starts (and rclpy in this process) runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID claimed for this
session alone (tirebench_bringup.ros_environment), and every process is
stopped, by process group, when its test ends — passed or failed.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

from tirebench_bringup.node_process import NodeProcess, node_command
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment
from tirebench_model.parameters import BenchParameters, ParameterWarning, load_parameter_set

if TYPE_CHECKING:  # rclpy is imported only by the fixtures that use it
    from tirebench_bringup.graph import GraphObserver

REPO_ROOT = Path(__file__).resolve().parent.parent
VENV = Path(sys.prefix)

_claim = None


def pytest_configure(config: pytest.Config) -> None:
    # Before anything imports rclpy: this process joins the isolated graph too.
    global _claim
    _claim = claim_domain_id()
    os.environ.update(ros_environment(_claim.domain_id))
    os.environ.setdefault("AMENT_PREFIX_PATH", str(VENV))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS graph: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}; "
        f"venv {VENV}"
    )


def pytest_unconfigure(config: pytest.Config) -> None:
    if _claim is not None:
        _claim.release()


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """The environment of this session's isolated, loopback-only ROS graph."""
    return ros_environment(int(os.environ["ROS_DOMAIN_ID"]))


class NodeLauncher:
    """Starts node processes for one test and stops them all at its end."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.processes: list[NodeProcess] = []

    def run_node(
        self,
        package: str,
        executable: str,
        *ros_args: str,
        env: dict[str, str] | None = None,
        name: str | None = None,
    ) -> NodeProcess:
        """Start ``<package> <executable> --ros-args ...`` as ``ros2 run`` would."""
        run_env = env if env is not None else self.env
        command = node_command(package, executable, list(ros_args), env=run_env)
        return self.run_command(name or executable, command, env=run_env)

    def run_command(
        self, name: str, command: list[str], env: dict[str, str] | None = None
    ) -> NodeProcess:
        process = NodeProcess.start(
            name, command, self.log_dir / f"{name}.log", env=env if env is not None else self.env
        )
        self.processes.append(process)
        return process

    def stop_all(self) -> None:
        for process in reversed(self.processes):
            process.stop()


@pytest.fixture
def node_launcher(
    ros_env: dict[str, str], tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[NodeLauncher]:
    """Start node processes; they are reaped when the test ends, whatever happens.

    On failure the logs of every process are printed with the report.
    """
    launcher = NodeLauncher(ros_env, tmp_path / "logs")
    try:
        yield launcher
    finally:
        launcher.stop_all()
        report = getattr(request.node, "rep_call", None)
        if report is not None and report.failed:
            for process in launcher.processes:
                print(f"----- log of {process.name} (exit {process.returncode}) -----")
                print(process.log_text()[-4000:])


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    report = yield
    setattr(item, f"rep_{report.when}", report)
    return report


@pytest.fixture
def graph() -> Iterator[GraphObserver]:
    """A GraphObserver on this session's graph (introspection and message collection)."""
    from tirebench_bringup.graph import GraphObserver

    observer = GraphObserver()
    try:
        yield observer
    finally:
        observer.close()


@pytest.fixture(scope="session")
def bench() -> BenchParameters:
    """The default parameter set ``bench`` (the thesis's non-conservative K_f ≠ K_m kept)."""
    return load_parameter_set("bench")


@pytest.fixture(scope="session")
def physical_motor() -> BenchParameters:
    """``bench_physical_motor``: the bench with K_f = K_m."""
    return load_parameter_set("bench_physical_motor")


@pytest.fixture(scope="session")
def thesis() -> BenchParameters:
    """``thesis_2008``: the printed values (its σ2 < 0 is warned about; the warning is silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        return load_parameter_set("thesis_2008")
