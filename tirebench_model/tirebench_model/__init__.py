"""tirebench_model: the tire–roller bench model (docs/model.md §1–§3, §7), ROS-free.

Modules:
    parameters       parameter sets (YAML, ROS 2 parameter-file format) and their validation:
                     parameter_records (the records), parameter_loading (the loader),
                     parameter_set_files (the shipped sets and presets)
    friction         friction models of §3 (LuGre lumped/rolling/distributed, Burckhardt, Magic
                     Formula) and their registry
    roller_load      T_load(ω2) and its derivatives
    kinematics       slip velocity and slip ratio
    dynamics         the bench equations of §2, energy terms
    simulator        BenchSimulator: fixed-step (real time) and adaptive integrators
    simulation       offline open-/closed-loop runs, CSV
    operating_point  quasi-steady operating points, speed limits
    consistency      the §4/§7 consistency report
    cli              command line (simulate, consistency, parameter-sets)
    bench_sample     BenchSample: one sample of either plant, as PlantState carries it

Nothing here imports rclpy or a message package
(tests/tirebench_node/test_ros_free_libraries.py); the nodes that run this model
are tirebench_plant's.
"""

from __future__ import annotations

from .dynamics import BenchDynamics, BenchMeasurement, BenchState, EnergyLedger
from .friction import FrictionModel, FrictionPeak, MapPartials, make_friction_model
from .parameters import (
    BenchParameters,
    FrictionParameters,
    ParameterError,
    ParameterWarning,
    available_friction_presets,
    available_parameter_sets,
    load_friction_preset,
    load_parameter_set,
    parameters_from_mapping,
)
from .roller_load import RollerLoadTorque, roller_load_torque, roller_load_torque_derivatives
from .simulator import BenchSimulator

__all__ = [
    "BenchDynamics",
    "BenchMeasurement",
    "BenchParameters",
    "BenchSimulator",
    "BenchState",
    "EnergyLedger",
    "FrictionModel",
    "FrictionParameters",
    "FrictionPeak",
    "MapPartials",
    "ParameterError",
    "ParameterWarning",
    "RollerLoadTorque",
    "available_friction_presets",
    "available_parameter_sets",
    "load_friction_preset",
    "load_parameter_set",
    "make_friction_model",
    "parameters_from_mapping",
    "roller_load_torque",
    "roller_load_torque_derivatives",
]
