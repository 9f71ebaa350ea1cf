"""Fixtures of the plant-package tests: starting the driver node the way ``ros2 run`` would."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tirebench_bringup.node_process import ExecutableNotFound, NodeProcess, find_executable


@pytest.fixture
def start_driver(node_launcher) -> Callable[..., NodeProcess]:
    """``start_driver(link, "name:=value", ...)``: the driver node on ``link``, reaped with the
    test.

    ``ros2 run tirebench_plant driver_node`` once the package installs the
    executable; until then the module itself (``python -m``), from the same
    PYTHONPATH.
    """

    def start(link: Path, *parameters: str) -> NodeProcess:
        ros_args = ["-p", f"device:={link}"]
        for assignment in parameters:
            ros_args += ["-p", assignment]
        try:
            find_executable("tirebench_plant", "driver_node", node_launcher.env)
        except ExecutableNotFound:
            return node_launcher.run_command(
                "driver",
                [sys.executable, "-m", "tirebench_plant.driver_node", "--ros-args", *ros_args],
            )
        return node_launcher.run_node("tirebench_plant", "driver_node", *ros_args, name="driver")

    return start
