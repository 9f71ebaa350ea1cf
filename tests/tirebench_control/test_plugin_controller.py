"""A control law from outside the package registers itself and runs (issue 27).

The plugin (plugins/slip_proportional.py) touches no product file: importing it
registers its kind and gains record, after which the registry, the offline
closed loop and the controller node's law setup run it like a built-in law.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from tirebench_control.closed_loop import initial_state_with_errors, run_closed_loop
from tirebench_control.controller_factory import build_controller
from tirebench_control.controller_registry import (
    controller_kind,
    controller_kinds,
    gains_for,
    unregister,
)
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import GainError, forget_gains_record, gain_table, gains_types
from tirebench_control.law_setup import LawSetup, effective_gains
from tirebench_model.friction.base import FrictionModel
from tirebench_model.parameters import BenchParameters
from tirebench_trajectory.reference_samples import ReferenceSamples

PLUGIN = Path(__file__).resolve().parent / "plugins" / "slip_proportional.py"
NAME = "slip_proportional_plugin"


@pytest.fixture
def plugin() -> Iterator[ModuleType]:
    """The plugin imported (so registered) for one test, and unregistered after it."""
    spec = importlib.util.spec_from_file_location(NAME, PLUGIN)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = module  # its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        unregister("slip_p")
        forget_gains_record("slip_p")
        sys.modules.pop(NAME, None)


def test_importing_the_plugin_registers_its_kind_and_gains(plugin: ModuleType) -> None:
    assert controller_kinds()[-1] == "slip_p" and gains_types()[-1] == "slip_p"
    kind = controller_kind("slip_p")
    assert kind.gains_record is plugin.SlipProportionalGains
    assert not kind.takes_observer and not kind.steps_per_period
    assert gains_for("slip_p", {"slip_bandwidth": 40.0}) == plugin.SlipProportionalGains(40.0)
    with pytest.raises(GainError, match=r"'slip_bandwidth' \(ω_s\) = -1.0 is outside"):
        gains_for("slip_p", {"slip_bandwidth": -1.0})
    with pytest.raises(GainError, match="unknown gain 'slip_gain' for controller type 'slip_p'"):
        gains_for("slip_p", {"slip_gain": 50.0})


def test_the_plugin_law_closes_the_loop(
    plugin: ModuleType,
    bench: BenchParameters,
    bench_map: FrictionModel,
    references: dict[str, ReferenceSamples],
) -> None:
    reference = references["constant"]
    law = build_controller("slip_p", bench, bench_map, {"slip_bandwidth": 30.0})
    assert isinstance(law, plugin.SlipProportionalController)
    with pytest.raises(GainError, match="controller 'slip_p' takes observer = none"):
        build_controller("slip_p", bench, bench_map, observer=ObserverSettings("model"))
    initial = initial_state_with_errors(reference, bench, law, slip_error=0.05)
    result = run_closed_loop(bench, reference, law, control_period=1e-3, initial=initial, steps=600)
    error = np.abs(result.slip_velocity_error)
    assert error[0] == pytest.approx(0.05, rel=1e-6)
    # ω_s = 30 rad/s: after 0.5 s (15 time constants) only the steady error of a loop
    # without integral action is left, far below the initial 0.05 m/s.
    assert np.max(error[500:]) < 0.005, np.max(error[500:])
    assert np.all(np.isfinite(result.voltage_applied))
    assert result.controller_kind == "slip_p"
    assert result.controller_description.startswith("slip_p (slip_bandwidth=30.0, ")
    assert result.controller_friction == bench_map.name


def test_the_node_setup_builds_and_describes_the_plugin_law(
    plugin: ModuleType, bench: BenchParameters
) -> None:
    given = {"gains.slip_bandwidth": 40.0, "gains.current_bandwidth": 400.0}
    setup = LawSetup.from_parameters("slip_p", bench, given, ("none", 10.0, 0.0))
    law = setup.build(setup.start_gains(given, 1e-3))
    assert isinstance(law, plugin.SlipProportionalController)
    gains = effective_gains(law)
    assert gains == {
        "slip_bandwidth": 40.0,
        "current_bandwidth": 400.0,
        "voltage_limit": bench.supply_voltage,
    }
    # What the node declares as gains.<name>: the plugin record's own table.
    table = gain_table(law.gains)
    assert table["slip_bandwidth"].description() == "ω_s, bandwidth of the slip loop [rad/s]"
    assert not any(spec.fixed for spec in table.values())
    assert setup.build({**gains, "slip_bandwidth": 20.0}).gains.slip_bandwidth == 20.0
