"""Each node's parameters over DDS, through rclpy's parameter client (what ``ros2 param`` calls).

list/get/describe show every parameter the node uses — the bench set's keys
from the set's defaults included — with its unit and range; a read-only one
refuses a set with a reason; an out-of-range set is refused and leaves the
value as it was; a dump restarts the node with the same parameters.  And a
malformed parameter file stops each node with exit status 2 and one last line
naming the file and the key, before rcl sees it.
"""

from __future__ import annotations

import math

import pytest
import yaml
from conftest import NodeLauncher
from parameter_file_support import write_malformed
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from tirebench_bringup.graph import GraphObserver
from tirebench_model.parameters import BenchParameters, load_parameter_set, parameter_set_path

pytestmark = pytest.mark.ros

NODES = {  # name -> (package, executable, extra ROS arguments)
    "plant": ("tirebench_plant", "plant_node", ()),
    "trajectory": ("tirebench_trajectory", "trajectory_node", ("-p", "maneuver:=constant")),
    "controller": ("tirebench_control", "controller_node", ()),
}
BENCH_KEYS = [name for name in BenchParameters.RANGES] + [
    "name",
    "friction.model",
    "friction.preset",
    "friction.bristle_stiffness",
    "friction.cell_count",
]
OWN_KEYS = {
    "plant": [
        "mode",
        "control_period",
        "command_timeout",
        "over_current_limit",
        "tire_speed_limit",
        "roller_speed_limit",
        "stateless_friction",
        "autostart",
        "parameter_set",
    ],
    "trajectory": [
        "mode",
        "control_period",
        "maneuver",
        "maneuver_set",
        "lookahead_steps",
        "friction_map.model",
        "friction_map.bristle_stiffness",
    ],
    "controller": [
        "mode",
        "control_period",
        "controller",
        "reference_wait",
        "max_input_age",
        "gains.slip_gain",
        "gains.current_gain",
        "gains.lyapunov_weight",
        "gains.roller_speed_gain",
        "gains.voltage_limit",
        "friction_map.model",
    ],
}


def wait(graph, future, timeout=20.0):
    assert graph.wait_for(future.done, timeout), "parameter service did not answer"
    return future.result()


class Client:
    """A node's parameter services through rclpy's AsyncParameterClient."""

    def __init__(self, graph, node: str) -> None:
        self.graph = graph
        self.client = AsyncParameterClient(graph.node, node)
        assert self.client.wait_for_services(timeout_sec=30.0), f"no parameter services of {node}"

    def names(self) -> list[str]:
        return list(wait(self.graph, self.client.list_parameters()).result.names)

    def get(self, names):
        values = wait(self.graph, self.client.get_parameters(list(names))).values
        return {
            name: parameter_value_to_python(value)
            for name, value in zip(names, values, strict=True)
        }

    def describe(self, names):
        return dict(
            zip(
                names,
                wait(self.graph, self.client.describe_parameters(list(names))).descriptors,
                strict=True,
            )
        )

    def set(self, name, value):
        return wait(self.graph, self.client.set_parameters([Parameter(name, value=value)])).results[
            0
        ]


@pytest.fixture(scope="module")
def running_nodes(tmp_path_factory, ros_env):
    launcher = NodeLauncher(ros_env, tmp_path_factory.mktemp("parameter_services"))
    graph = GraphObserver("parameter_services_test")
    try:
        for name, (package, executable, extra) in NODES.items():
            launcher.run_node(package, executable, "-p", "parameter_set:=bench", *extra, name=name)
        yield graph, {name: Client(graph, f"/tirebench/{name}") for name in NODES}, launcher
    finally:
        launcher.stop_all()
        graph.close()


@pytest.mark.parametrize("node", sorted(NODES))
def test_list_get_describe_show_every_parameter_with_unit_and_range(running_nodes, node):
    _graph, clients, _launcher = running_nodes
    client = clients[node]
    names = client.names()
    missing = [key for key in BENCH_KEYS + OWN_KEYS[node] if key not in names]
    assert not missing, missing
    values = client.get(names)
    bench = load_parameter_set("bench")
    # The set's defaults, not given on the command line, are what the node shows.
    assert values["tire_radius"] == bench.tire_radius and values["friction.cell_count"] == 50
    assert values["friction.bristle_stiffness"] == bench.friction.values.bristle_stiffness
    assert values["tire_speed_rating"] == 250.0
    descriptors = client.describe(names)
    undescribed = [
        n
        for n, d in descriptors.items()
        if not d.description
        and n != "use_sim_time"
        and not n.startswith(("qos_overrides", "start_type_description"))
    ]
    assert not undescribed, undescribed
    assert (
        "[m]" in descriptors["tire_radius"].description
        and "(0, inf) m" in descriptors["tire_radius"].description
    )
    assert descriptors["tire_radius"].read_only
    period = descriptors["control_period"]
    assert (
        period.read_only
        and period.floating_point_range[0].from_value == 1e-5
        and period.floating_point_range[0].to_value == 1.0
    )
    cells = descriptors["friction.cell_count"].integer_range[0]
    assert (cells.from_value, cells.to_value) == (1, 100000)
    if node == "controller":
        assert (
            values["gains.slip_gain"] == 50.0
            and values["gains.voltage_limit"] == bench.supply_voltage
        )
        assert (
            "1/s" in descriptors["gains.slip_gain"].description
            and not descriptors["gains.slip_gain"].read_only
        )
        assert descriptors["controller"].read_only
    if node == "plant":
        assert values["over_current_limit"] == pytest.approx(1.2 * bench.current_limit)
        assert "(0, 250] rad/s" in descriptors["tire_speed_limit"].description


@pytest.mark.parametrize(
    "node,name,value",
    [
        ("plant", "mode", "realtime"),
        ("plant", "supply_voltage", 12.0),
        ("plant", "friction.model", "burckhardt"),
        ("controller", "controller", "pi"),
        ("controller", "control_period", 2e-3),
        ("trajectory", "maneuver", "ramp"),
        # Safety-relevant: a longer lifeline would keep a node alive past its launcher.
        ("plant", "lifeline_timeout", 60.0),
        ("controller", "lifeline_timeout", 1.0),
    ],
)
def test_read_only_parameters_refuse_a_set_with_a_reason(running_nodes, node, name, value):
    _graph, clients, _launcher = running_nodes
    before = clients[node].get([name])[name]
    result = clients[node].set(name, value)
    assert not result.successful and "read-only" in result.reason, result.reason
    assert clients[node].get([name])[name] == before


@pytest.mark.parametrize(
    "node,name,value,reason",
    [
        ("controller", "gains.slip_gain", -1.0, "outside its allowed range"),
        ("controller", "gains.current_gain", 0.0, "outside its allowed range"),
        ("controller", "reference_wait", -5.0, "outside its allowed range"),
        ("plant", "command_timeout", -5.0, "outside its allowed range"),
        ("plant", "tire_speed_limit", 1e9, "(0, 250] rad/s"),
        ("plant", "over_current_limit", 6.0, "(0, 5] A"),
        ("controller", "gains.slip_gain", "fast", "type"),
    ],
)
def test_out_of_range_sets_are_refused_and_change_nothing(running_nodes, node, name, value, reason):
    _graph, clients, _launcher = running_nodes
    before = clients[node].get([name])[name]
    result = clients[node].set(name, value)
    assert not result.successful and reason in result.reason, result.reason
    assert clients[node].get([name])[name] == before


def test_a_dump_restarts_the_node_identically(running_nodes, tmp_path):
    graph, clients, launcher = running_nodes
    client = clients["controller"]
    names = client.names()
    values = client.get(names)
    nested: dict = {}
    for name, value in values.items():  # as `ros2 param dump` writes it: groups nested
        node = nested
        *groups, leaf = name.split(".")
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    dump = tmp_path / "controller.yaml"
    dump.write_text(yaml.safe_dump({"/tirebench/controller_copy": {"ros__parameters": nested}}))
    launcher.run_node(
        "tirebench_control",
        "controller_node",
        "--params-file",
        str(dump),
        "-r",
        "__node:=controller_copy",
        name="controller_copy",
    )
    copy = Client(graph, "/tirebench/controller_copy")
    assert sorted(copy.names()) == sorted(names)
    again = copy.get(names)
    for name in names:
        assert again[name] == values[name] or (
            isinstance(values[name], float) and math.isnan(values[name])
        ), name


# The cases (binary, null and the rest are the same reader: test_parameter_file, the CLI
# tests).
MALFORMED_CASES = ["not_yaml", "list", "empty"]


@pytest.mark.parametrize("case", MALFORMED_CASES)
def test_malformed_files_stop_the_plant_with_one_line(node_launcher, tmp_path, case):
    path, key = write_malformed(tmp_path)[case]
    process = node_launcher.run_node(
        "tirebench_plant", "plant_node", "--params-file", str(path), name=case
    )
    assert process.wait(60) == 2, process.log_text()
    log = process.log_text()
    last = log.strip().splitlines()[-1]
    assert str(path) in last and key in last, log
    assert "Traceback" not in log


@pytest.mark.parametrize(
    "package,executable",
    [
        ("tirebench_trajectory", "trajectory_node"),
        ("tirebench_control", "controller_node"),
        ("tirebench_plant", "driver_node"),
        ("tirebench_bringup", "recorder_node"),
    ],
)
def test_every_node_reads_parameter_files_the_same_way(
    node_launcher, tmp_path, package, executable
):
    path, key = write_malformed(tmp_path)["list"]
    process = node_launcher.run_node(
        package, executable, "--params-file", str(path), name=executable
    )
    assert process.wait(60) == 2, process.log_text()
    log = process.log_text()
    assert str(path) in log.strip().splitlines()[-1] and key in log.strip().splitlines()[-1], log
    assert "Traceback" not in log


def test_supply_voltage_1e9_stops_the_node_naming_file_and_key(node_launcher, tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text(
        parameter_set_path("bench")
        .read_text()
        .replace("supply_voltage: 24.0", "supply_voltage: 1e9")
    )
    process = node_launcher.run_node(
        "tirebench_plant", "plant_node", "--params-file", str(path), name="huge"
    )
    assert process.wait(60) == 2, process.log_text()
    last = process.log_text().strip().splitlines()[-1]
    assert str(path) in last and "'supply_voltage' = 1000000000.0" in last, last


def test_speed_limit_above_its_rating_is_warned_and_held_at_the_rating(node_launcher, graph):
    node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        "-p",
        "tire_speed_limit:=1e9",
        "-r",
        "__node:=plant_rated",
        name="plant_rated",
    )
    client = Client(graph, "/tirebench/plant_rated")
    assert client.get(["tire_speed_limit"])["tire_speed_limit"] == 250.0
    log = node_launcher.processes[-1].log_text()
    assert "'tire_speed_limit' = 1000000000.0 is above 'tire_speed_rating' = 250" in log


@pytest.mark.parametrize(
    "given,expected",
    [
        # The range that keeps "gone within 2 s of the launcher" whatever a file says.
        (
            "lifeline_timeout:=1e9",
            "'lifeline_timeout' (t_life) = 1000000000.0 is outside its allowed range: "
            "a number in (0, 1.5] s",
        ),
        # A misspelling is answered with the node's own parameter, not a bench key.
        (
            "tyre_speed_limit:=100",
            "unknown parameter 'tyre_speed_limit' of plant; did you mean 'tire_speed_limit'?",
        ),
    ],
)
def test_a_node_refuses_at_start_what_the_launcher_refuses_before_it(
    node_launcher, given, expected
):
    """The node declares from the table the launcher checks with (test_launch_validation.py)."""
    process = node_launcher.run_node(
        "tirebench_plant", "plant_node", "-p", given, name=given.split(":")[0]
    )
    assert process.wait(60) == 2, process.log_text()
    last = process.log_text().strip().splitlines()[-1]
    assert expected in last and "Traceback" not in process.log_text(), last
