"""The controller node's parameter table: law, timing, observer, the key families (no ROS).

The controller node declares every one from here
(:mod:`tirebench_control.controller_node`) and ``tirebench launch`` validates a
launch's controller values with the same records before anything starts.
``gains.*``, ``friction_map.*`` and ``observer_friction.*`` are checked as the
node checks them: by building the law (:func:`controller_law`, through
:class:`tirebench_control.law_setup.LawSetup`).  At run time ``gains.*`` (not
the ones the kind or the period fixes) and the two timing parameters may
change; during a maneuver the timing parameters only towards safety (a
shorter wait, a younger input).
"""

from __future__ import annotations

from collections.abc import Mapping

from tirebench_control.controller import Controller
from tirebench_control.controller_registry import controller_kinds
from tirebench_control.friction_observer import (
    INJECTION_GAIN,
    INNOVATION_FILTER,
    OBSERVER_KINDS,
    ObserverSettings,
)
from tirebench_control.law_setup import FRICTION_MAP, GAINS, OBSERVER_FRICTION, LawSetup
from tirebench_model.parameters import BenchParameters
from tirebench_node.runtime_parameters import CONTROL_PERIOD, MODE
from tirebench_params.node_parameter import NodeParameter, ParameterDefault, ParameterTable
from tirebench_params.ranges import Range
from tirebench_plant.bench_parameter_table import bench_node_table

#: The key families of the node: gains, the controller's map μ̂, the observer's model.
FAMILIES = (GAINS, FRICTION_MAP, OBSERVER_FRICTION)

#: The timing parameters a run may change (applied from the next step).
TIMING_PARAMETERS: tuple[NodeParameter[float], ...] = (
    NodeParameter(
        "reference_wait",
        0.4,
        "lockstep: wait this long for a state's reference [s] (wall clock)",
        Range("t_ref", "s", low=0.0, high=60.0, low_open=True),
        read_only=False,
    ),
    NodeParameter(
        "max_input_age",
        0.005,
        "realtime: oldest usable state or reference [s]",
        Range("t_age", "s", low=0.0, high=60.0, low_open=True),
        read_only=False,
    ),
)

_OBSERVER_DEFAULTS = ObserverSettings()
#: The observer's parameters; L_o and τ_ν as the observer states them.
OBSERVER_PARAMETERS: tuple[NodeParameter[ParameterDefault], ...] = (
    NodeParameter(
        "observer",
        _OBSERVER_DEFAULTS.kind,
        "friction-state observer of the backstepping law (docs/model.md §5.1)",
        OBSERVER_KINDS,
    ),
    NodeParameter(
        "observer_injection_gain",
        _OBSERVER_DEFAULTS.injection_gain,
        INJECTION_GAIN.description(),
        INJECTION_GAIN.allowed,
    ),
    NodeParameter(
        "observer_innovation_filter",
        _OBSERVER_DEFAULTS.innovation_time_constant,
        INNOVATION_FILTER.description(),
        INNOVATION_FILTER.allowed,
    ),
)


def controller_kind_parameter() -> NodeParameter[str]:
    """``controller``: one of the kinds registered now (a plugin registers more)."""
    return NodeParameter(
        "controller", "backstepping", "control law (docs/model.md §5)", controller_kinds()
    )


def controller_table() -> ParameterTable:
    """Every parameter the controller node declares: mode, period, kind, timing, observer, the
    three families, the bench's, the runtime's."""
    return bench_node_table(
        "controller",
        (
            MODE,
            CONTROL_PERIOD,
            controller_kind_parameter(),
            *TIMING_PARAMETERS,
            *OBSERVER_PARAMETERS,
        ),
        FAMILIES,
    )


#: The controller's own parameter names (the bench set's keys and the families aside).
OWN_PARAMETERS = controller_table().names()


def controller_law(
    values: Mapping[str, object], params: BenchParameters
) -> tuple[LawSetup, Controller]:
    """The law setup and the law the controller node runs with its parameter ``values``
    (its own — the table's defaults for those not given — and the families' keys).

    Raises:
        ParameterError: an invalid friction key of the map or the observer's model.
        GainError: an unknown or invalid gain or observer setting.
    """
    table = controller_table().by_name()

    def own(name: str) -> object:
        return values.get(name, table[name].default)

    def real(name: str) -> float:
        value = own(name)
        # The table's check comes first: a number.
        assert isinstance(value, int | float) and not isinstance(value, bool), (name, value)
        return float(value)

    observer = (
        str(own("observer")),
        real("observer_injection_gain"),
        real("observer_innovation_filter"),
    )
    setup = LawSetup.from_parameters(str(own("controller")), params, values, observer)
    return setup, setup.build(setup.start_gains(values, real(CONTROL_PERIOD.name)))
