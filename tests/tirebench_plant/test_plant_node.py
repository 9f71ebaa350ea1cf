"""The plant node's safety rules over DDS: this test process plays the controller."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import NodeLauncher

from tirebench_model.parameter_perturbation import perturb
from tirebench_model.parameters import load_parameter_set
from tirebench_model.simulator import BenchSimulator
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_msgs.srv import ResetBench, SetEmergencyStop
from tirebench_node import topics

pytestmark = pytest.mark.ros

NS = "/tirebench/"
COMMAND_TIMEOUT = 2.0  # s, wall clock


class FakeController:
    """Answers the plant node's PlantState samples with chosen voltages."""

    def __init__(self, graph) -> None:
        self.graph = graph
        self.states: list = []
        self.publisher = graph.node.create_publisher(
            MotorCommand, NS + topics.MOTOR_COMMAND, topics.BENCH_QOS
        )
        self.subscription = graph.node.create_subscription(
            PlantState, NS + topics.PLANT_STATE, self.states.append, topics.BENCH_QOS
        )
        self.MotorCommand = MotorCommand

    def wait_for_state(self, step: int, timeout: float = 10.0):
        assert self.graph.wait_for(lambda: any(s.step == step for s in self.states), timeout), (
            f"no PlantState for step {step}; got {[s.step for s in self.states[-5:]]}"
        )
        return next(s for s in self.states if s.step == step)

    def command(self, step: int, voltage: float, **identity):
        """The answer to the state of ``step``, echoing its run_id and sample_token (or
        ``identity``)."""
        state = self.wait_for_state(step)
        fields = {"run_id": state.run_id, "sample_token": state.sample_token, **identity}
        return self.MotorCommand(step=step, voltage=voltage, **fields)

    def answer(self, step: int, voltage: float):
        """Command ``voltage`` for ``step``; returns the next state (step + 1)."""
        self.publisher.publish(self.command(step, voltage))
        return self.wait_for_state(step + 1)

    def call(self, service_type, name: str, request):
        return self.graph.call_service(service_type, NS + name, request)


@pytest.fixture(scope="class")
def plant_node(ros_env, tmp_path_factory):
    """One plant node for the tests of its rules (class scope: a node start is seconds).

    Each test begins with its own reset (which clears trips, counters, the held command and the
    run identity) and gets its own controller (fresh subscription, fresh list of states); the
    e-stop, which a reset keeps, is released before each test (:func:`plant`).
    """

    launcher = NodeLauncher(ros_env, tmp_path_factory.mktemp("plant_logs"))
    try:
        # The tests answer each step by hand, with service calls in between; on a loaded
        # machine one exchange can take a good part of a second, so the fail-safe timeout
        # is long enough not to fire unless a test means it to.
        yield launcher.run_node(
            "tirebench_plant", "plant_node", "-p", f"command_timeout:={COMMAND_TIMEOUT!r}"
        )
    finally:
        launcher.stop_all()


@pytest.fixture
def plant(plant_node, graph):
    assert plant_node.is_running(), plant_node.log_text()
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30)
    controller = FakeController(graph)
    assert graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, subscribers=1, timeout=10)
    graph.spin(0.5)  # let the plant's publisher match this process's subscription
    # The node outlives each test: no test inherits an e-stop another left engaged.
    released = controller.call(
        SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, SetEmergencyStop.Request(engage=False)
    )
    assert released.success and not released.latched
    yield controller
    assert plant_node.is_running(), plant_node.log_text()


def reset(plant, current=0.0, tire_speed=0.0, roller_speed=0.0, step=0):
    response = plant.call(
        ResetBench,
        topics.RESET_SERVICE,
        ResetBench.Request(
            tire_speed=tire_speed,
            roller_speed=roller_speed,
            current=current,
            friction_at_steady_state=True,
            step=step,
            time=step * 1e-3,
        ),
    )
    assert response.success, response.message
    return plant.wait_for_state(step)


class TestRulesOnOnePlant:
    """The safety rules, each test on the one plant node of :func:`plant_node` (class scope:
    the tests below this class start plants of their own, with other parameters)."""

    def test_command_rules_over_dds(self, plant):
        reset(plant)
        state = plant.answer(0, 6.0)
        assert state.applied_voltage == 6.0 and not state.command_timeout
        state = plant.answer(1, math.nan)  # refused, counted, 0 V (not the last 6 V)
        assert state.command_rejected and state.applied_voltage == 0.0
        assert state.rejected_commands == 1
        state = plant.answer(2, 30.0)  # beyond V_s = 24 V: clipped and counted
        assert (
            state.voltage_clipped and state.applied_voltage == 24.0 and state.clipped_commands == 1
        )
        state = plant.answer(3, -100.0)
        assert state.applied_voltage == -24.0 and state.clipped_commands == 2

        response = plant.call(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, SetEmergencyStop.Request(engage=True)
        )
        assert response.success and response.latched
        for step in range(4, 8):
            state = plant.answer(step, 5.0)
            assert state.emergency_stop_latched and state.applied_voltage == 0.0
        response = plant.call(
            SetEmergencyStop, topics.EMERGENCY_STOP_SERVICE, SetEmergencyStop.Request(engage=False)
        )
        assert not response.latched
        state = plant.answer(8, 5.0)
        assert not state.emergency_stop_latched and state.applied_voltage == 5.0

    def test_missing_command_times_out_to_zero_volts(self, plant):
        reset(plant)
        plant.answer(0, 8.0)
        # No answer to step 1: after the timeout the step runs at 0 V.
        state = plant.wait_for_state(2, timeout=COMMAND_TIMEOUT + 10.0)
        assert state.command_timeout and state.applied_voltage == 0.0 and state.timed_out_steps == 1
        assert plant.answer(2, 8.0).applied_voltage == 8.0

    def test_over_current_trips_and_latches_until_reset(self, plant):
        # Trip level 1.2 x current_limit = 3 A on `bench`; start above it.
        state = reset(plant, current=3.5)
        assert state.over_current_tripped
        for step in range(0, 3):
            state = plant.answer(step, 10.0)
            assert state.over_current_tripped and state.applied_voltage == 0.0
        state = reset(plant, current=0.5, step=100)
        assert not state.over_current_tripped
        assert plant.answer(100, 10.0).applied_voltage == 10.0

    def test_over_speed_trips(self, plant):
        state = reset(plant, tire_speed=250.0, roller_speed=80.0)
        assert state.over_speed_tripped
        assert plant.answer(0, 5.0).applied_voltage == 0.0

    def test_only_the_first_answer_of_this_run_to_a_published_sample_is_applied(self, plant):
        reset(plant)
        state = plant.wait_for_state(0)
        assert state.run_id == 0 and not state.command_conflict  # a reset without a run: run 0
        # Another run's answer, then this run's: only the latter counts.
        plant.publisher.publish(plant.command(0, 20.0, run_id=state.run_id ^ 0xDEAD))
        state = plant.answer(0, 6.0)
        assert (
            state.applied_voltage == 6.0 and state.foreign_commands == 1 and state.command_conflict
        )
        # Two answers for step 1 (a second source echoing the run): the first is applied, the
        # second rejected and counted — it shows on the sample after it was taken.
        first, second = plant.command(1, 3.0), plant.command(1, 9.0)
        plant.publisher.publish(first)
        plant.publisher.publish(second)
        state = plant.wait_for_state(2)
        assert state.applied_voltage == 3.0
        # A command for step 3 sent before sample 3 exists (here: right behind the answer to
        # step 2, so it arrives just after the plant moved to step 3) cannot carry sample 3's
        # token: it is foreign, never the answer of step 3.
        early = plant.MotorCommand(
            step=3, run_id=state.run_id, voltage=20.0, sample_token=state.sample_token
        )  # a guess: sample 2's token
        plant.publisher.publish(plant.command(2, 4.0))
        plant.publisher.publish(early)
        state = plant.wait_for_state(3)
        assert state.applied_voltage == 4.0
        state = plant.answer(3, 5.0)
        assert state.applied_voltage == 5.0
        assert (state.duplicate_commands, state.foreign_commands) == (1, 2)
        states = {s.step: s for s in plant.states}
        assert any(states[k].command_conflict for k in (2, 3))  # the duplicate's flag
        assert any(states[k].command_conflict for k in (3, 4))  # the early command's flag

    def test_a_new_run_starts_with_its_own_identity(self, plant):
        reset(plant)
        plant.answer(0, 6.0)
        response = plant.call(
            ResetBench,
            topics.RESET_SERVICE,
            ResetBench.Request(
                friction_at_steady_state=True, step=10, time=0.01, run_id=0x0123456789ABCDEF
            ),
        )
        assert response.success and "0123456789abcdef" in response.message
        state = plant.wait_for_state(10)
        assert state.run_id == 0x0123456789ABCDEF and state.foreign_commands == 0
        # An answer of the previous run (run 0) is foreign now; this run's is applied.
        plant.publisher.publish(plant.command(10, 20.0, run_id=0))
        state = plant.answer(10, 2.0)
        assert state.applied_voltage == 2.0 and state.foreign_commands == 1


def test_a_plant_of_a_launcher_accepts_only_that_runs_reset(node_launcher, graph):
    """A plant started with a lifeline serves that launcher's run: another run id's reset is
    refused."""

    # No heartbeat comes from this test: the plant lives through its first-heartbeat grace (10 s).
    node_launcher.run_node("tirebench_plant", "plant_node", "-p", "lifeline:='00000000000000aa'")
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30)
    other = graph.call_service(
        ResetBench,
        NS + topics.RESET_SERVICE,
        ResetBench.Request(friction_at_steady_state=True, run_id=0xBB),
    )
    assert not other.success
    assert (
        "belongs to run 00000000000000aa" in other.message and "00000000000000bb" in other.message
    )
    own = graph.call_service(
        ResetBench,
        NS + topics.RESET_SERVICE,
        ResetBench.Request(friction_at_steady_state=True, run_id=0xAA),
    )
    assert own.success, own.message


def test_a_plant_with_the_runs_key_applies_only_commands_with_its_code(
    node_launcher, graph, tmp_path
):
    """Issue 29, over DDS: a plant started with a command key (TIREBENCH_COMMAND_KEY_FILE, a
    private file) applies a command only if its mac is the key's code of its run, step, token
    and voltage; a copy without it, or with the code of another voltage, is counted as
    unauthenticated and never applied, before or after the right one.  A key file that others
    may read stops the plant at start: exit 2, one line naming it."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tirebench_model.command_authentication import (
        KEY_FILE_VARIABLE,
        CommandAuthenticator,
        key_text,
        new_key,
    )

    key = new_key()
    readable_file, key_file = tmp_path / "readable.key", tmp_path / "run.key"
    readable_file.write_text(key_text(key))
    readable_file.chmod(0o644)
    key_file.write_text(key_text(key))
    key_file.chmod(0o600)
    readable = node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        env={**node_launcher.env, KEY_FILE_VARIABLE: str(readable_file)},
        name="plant_readable_key",
    )
    node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        "-p",
        f"command_timeout:={COMMAND_TIMEOUT!r}",
        env={**node_launcher.env, KEY_FILE_VARIABLE: str(key_file)},
    )
    status: dict[str, str] = {}
    diagnostics = graph.node.create_subscription(
        DiagnosticArray,
        topics.DIAGNOSTICS,
        lambda a: [
            status.update({kv.key: kv.value for kv in s.values})
            for s in a.status
            if s.name == "tirebench: plant"
        ],
        10,
    )
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30)
    plant = FakeController(graph)
    assert graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, subscribers=1, timeout=10)
    graph.spin(0.5)
    controller = CommandAuthenticator(key)

    def signed(step: int, voltage: float, mac_voltage: float | None = None):
        command = plant.command(step, voltage)
        command.mac = controller.mac(
            command.run_id,
            step,
            command.sample_token,
            voltage if mac_voltage is None else mac_voltage,
        )
        return command

    reset(plant)
    plant.publisher.publish(plant.command(0, 20.0))  # a copycat: run and token, no code
    plant.publisher.publish(signed(0, 20.0, mac_voltage=6.0))  # the code of another voltage
    plant.publisher.publish(signed(0, 6.0))
    plant.publisher.publish(plant.command(0, -20.0))  # after the right one: still never applied
    state = plant.wait_for_state(1)
    assert state.applied_voltage == 6.0 and not state.command_timeout
    plant.publisher.publish(signed(1, 7.0))
    state = plant.wait_for_state(2)
    assert state.applied_voltage == 7.0
    assert (state.unauthenticated_commands, state.foreign_commands) == (3, 0)
    assert state.duplicate_commands == 0
    assert any(s.command_conflict for s in plant.states if s.step in (1, 2))
    assert graph.wait_for(lambda: status.get("unauthenticated_commands") == "3", 10), status
    assert status["command_authentication"] == "blake2b-64"
    graph.node.destroy_subscription(diagnostics)
    assert readable.wait(30) == 2, readable.log_text()
    last = readable.log_text().strip().splitlines()[-1]
    assert KEY_FILE_VARIABLE in last and "mode 0644" in last and "chmod 600" in last, last


def test_published_sensors_change_what_is_published_not_the_physics(node_launcher, graph):
    """With sensor keys (tirebench_model.published_sensors) the published current is read
    through the Hall sensor's ADC with bias and seeded noise, the same after every reset;
    the applied voltage and the safety rules are the physics' own."""

    node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        "-p",
        f"command_timeout:={COMMAND_TIMEOUT!r}",
        "-p",
        "sensor_current_noise:=0.01",
        "-p",
        "sensor_current_bias:=0.05",
        "-p",
        "sensor_seed:=5",
    )
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30)
    plant = FakeController(graph)
    assert graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, subscribers=1, timeout=10)
    graph.spin(0.5)
    step = 10.0 / 4096.0  # A per ADC count
    readings = []
    for _ in range(2):
        plant.states.clear()
        state = reset(plant, current=1.0, tire_speed=10.0, roller_speed=3.0)
        sequence = [state.current]
        for k in range(5):
            state = plant.answer(k, 2.0)
            assert state.applied_voltage == 2.0  # the command reaches the physics unchanged
            sequence.append(state.current)
        readings.append(sequence)
        assert plant.states[0].tire_speed == 10.0  # no encoders configured: exact speeds
    first = readings[0][0]
    assert first != 1.0 and abs(first - 1.05) < 0.06  # bias + noise, not the reset's 1 A
    for value in readings[0]:
        assert abs((value + 5.0) / step - round((value + 5.0) / step)) < 1e-6  # on the ADC grid
    assert readings[0] == readings[1]  # the seed restarts at every reset


def test_a_perturbed_plant_runs_the_perturbed_bench(node_launcher, graph):
    """``parameter_perturbation`` > 0: the published states are those of the offline simulator
    running ``perturb(bench, σ_p, seed)``, not the nominal bench's."""

    node_launcher.run_node(
        "tirebench_plant",
        "plant_node",
        "-p",
        f"command_timeout:={COMMAND_TIMEOUT!r}",
        "-p",
        "parameter_perturbation:=0.1",
        "-p",
        "perturbation_seed:=3",
    )
    assert graph.wait_for_endpoints(NS + topics.PLANT_STATE, publishers=1, timeout=30)
    plant = FakeController(graph)
    assert graph.wait_for_endpoints(NS + topics.MOTOR_COMMAND, subscribers=1, timeout=10)
    graph.spin(0.5)
    reset(plant, current=0.5, tire_speed=60.0, roller_speed=19.0)
    published = []
    for k in range(20):
        published.append(plant.answer(k, 6.0))
    nominal = load_parameter_set("bench")
    expected = {}
    for name, bench in (("perturbed", perturb(nominal, 0.1, 3)), ("nominal", nominal)):
        simulator = BenchSimulator(bench)
        simulator.reset(tire_speed=60.0, roller_speed=19.0, current=0.5, time=0.0)
        series = []
        for _ in range(20):
            simulator.step(6.0, 1e-3)
            series.append((simulator.state.tire_speed, simulator.state.current))
        expected[name] = np.array(series)
    got = np.array([(s.tire_speed, s.current) for s in published])
    np.testing.assert_allclose(got, expected["perturbed"], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(got - expected["nominal"])) > 1e-4
