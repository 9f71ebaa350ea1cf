"""The physics, trajectory and control libraries import with ROS absent (issue 16).

Only the nodes, their ROS parameters and the message side of the plant report
may import rclpy or a ROS interface package; every other module of
tirebench_params, tirebench_model, tirebench_hardware, tirebench_plant,
tirebench_trajectory and tirebench_control is a plain library.  Each is
imported in a fresh interpreter in which rclpy, rosidl and every
``*_msgs`` / ``*_interfaces`` package raise ImportError, so a new module that
reaches for ROS fails here by name.  The ROS-free topic names of the node
layer and the bag tools that use them (analysis, export) are checked the same way.
"""

from __future__ import annotations

import json
import subprocess
import sys

#: The modules that are ROS on purpose: the nodes, their ROS parameters and the PlantState /
#: diagnostic builder.
ROS_SIDE = {
    "tirebench_plant.plant_node",
    "tirebench_plant.plant_parameters",
    "tirebench_plant.driver_node",
    "tirebench_plant.driver_parameters",
    "tirebench_plant.bench_parameters",
    "tirebench_plant.plant_report",
    "tirebench_plant.command_intake",
    "tirebench_trajectory.trajectory_node",
    "tirebench_control.controller_node",
}
LIBRARIES = (
    "tirebench_params",
    "tirebench_model",
    "tirebench_hardware",
    "tirebench_plant",
    "tirebench_trajectory",
    "tirebench_control",
)
# The bag tools: analysis and export read bags where no ROS is installed; the parameter tables
# and the launcher's validation with them (a launch is judged before anything starts).
EXTRA_MODULES = (
    "tirebench_node",
    "tirebench_node.topic_names",
    "tirebench_node.runtime_parameters",
    "tirebench_node.run_notices",
    "tirebench_bringup.analysis",
    "tirebench_bringup.support_node_tables",
    "tirebench_bringup.launch_validation",
    "tirebench_identification.bag_export",
)

_PROBE = r"""
import importlib, importlib.abc, json, pkgutil, sys

def blocked(name):
    top = name.split(".")[0]
    return top in ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rpyutils") or top.endswith(
        ("_msgs", "_interfaces", "_srvs")
    )

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ImportError(f"{name} is blocked: this interpreter stands for one without ROS")
        return None

sys.meta_path.insert(0, NoRos())
libraries, ros_side, extra = json.loads(sys.argv[1])
names = list(extra)
for library in libraries:
    package = importlib.import_module(library)
    names.append(library)
    names += [m.name for m in pkgutil.walk_packages(package.__path__, library + ".")]
result = {"imported": [], "failed": {}, "ros_side_failed": []}
for name in sorted(set(names)):
    if name in ros_side:
        try:
            importlib.import_module(name)
        except ImportError:
            result["ros_side_failed"].append(name)
        continue
    try:
        importlib.import_module(name)
        result["imported"].append(name)
    except Exception as error:
        result["failed"][name] = f"{type(error).__name__}: {error}"
result["ros_modules_loaded"] = sorted(n for n in sys.modules if blocked(n))
print(json.dumps(result))
"""


def test_every_library_module_imports_without_ros() -> None:
    completed = subprocess.run(
        [sys.executable, "-c", _PROBE, json.dumps([LIBRARIES, sorted(ROS_SIDE), EXTRA_MODULES])],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout.strip().splitlines()[-1])
    assert result["failed"] == {}, "library modules that need ROS:\n" + "\n".join(
        f"  {name}: {why}" for name, why in result["failed"].items()
    )
    assert result["ros_modules_loaded"] == []
    # The blocker bites: each ROS-side module fails to import in that interpreter ...
    assert sorted(result["ros_side_failed"]) == sorted(ROS_SIDE)
    # ... and the walk reached the libraries' depth (the hardware and friction subpackages).
    imported = set(result["imported"])
    assert {
        "tirebench_model.dynamics",
        "tirebench_model.bench_sample",
        "tirebench_hardware.driver_core",
        "tirebench_hardware.sample_estimation",
        "tirebench_plant.simulated_plant",
        "tirebench_plant.device_simulator",
        "tirebench_model.friction",
        "tirebench_trajectory.reference_trajectory",
        "tirebench_control.backstepping",
        "tirebench_node.topic_names",
        "tirebench_bringup.analysis",
        # One parameter table per node, importable without rclpy.
        "tirebench_params.node_parameter",
        "tirebench_plant.plant_parameter_table",
        "tirebench_plant.driver_parameter_table",
        "tirebench_trajectory.trajectory_parameter_table",
        "tirebench_control.controller_parameter_table",
        "tirebench_bringup.support_node_tables",
        "tirebench_bringup.launch_validation",
    } <= imported
