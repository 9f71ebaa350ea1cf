"""Requests from anyone while a maneuver runs, over DDS: refused and noticed, or listed (issue 29).

One recorded ``tirebench launch --allow-retune`` of a 3 s ramp.  Once the plant has
passed step 200, this process — a stranger on the domain, knowing only what the
topics show (the run id on PlantState) — sends at once:

1. a StartManeuver of the same maneuver with the run's id, and one with an empty
   maneuver and a made-up run id (the trajectory would restart as another run);
2. the controller's reset (std_srvs/Trigger) and the plant's ResetBench with the run's id;
3. a loosening of the plant's ``command_timeout`` (10 s → 60 s);
4. a retune within the rules: ``gains.slip_gain`` 50 → 60, and a tightening of
   ``command_timeout`` 10 s → 5 s.

Then: every request of 1-3 is refused with its reason, the references never go
back, the run completes VALID with the five refusals counted as notices naming each
request, and the two accepted changes listed with step, node, old → new — in the
launcher's output and in the bag's verdict, with ``allow_retune`` in the bag's
configuration.  The same change without ``--allow-retune`` invalidates its run from
its step (tests/tirebench_bringup/test_runtime_parameters.py).
"""

from __future__ import annotations

import pytest
from launch_support import launch_and_collect

pytestmark = pytest.mark.ros

MANEUVERS = """
maneuvers:
  long_ramp:
    description: "test: 6 -> 7 m/s at 1 m/s^2 from t = 0.5 s"
    duration: 3.0
    speed: {type: ramp, start: 6.0, end: 7.0, acceleration: 1.0, start_time: 0.5, blend_time: 0.1}
"""
ASK_AFTER = 200  # the requests go out once the plant has passed this step
MADE_UP_RUN = 0x00C0FFEE00C0FFEE


class Stranger:
    """Sends every request at once mid-run (module docstring) and keeps each answer."""

    def __init__(self, graph) -> None:
        from rclpy.parameter_client import AsyncParameterClient
        from std_srvs.srv import Trigger

        from tirebench_msgs.srv import ResetBench, StartManeuver

        node = graph.node
        self.clients = {
            "start": node.create_client(StartManeuver, "/tirebench/start"),
            "reset": node.create_client(ResetBench, "/tirebench/reset"),
            "controller_reset": node.create_client(Trigger, "/tirebench/controller/reset"),
        }
        self.plant = AsyncParameterClient(node, "/tirebench/plant")
        self.controller = AsyncParameterClient(node, "/tirebench/controller")
        self.futures: dict[str, object] = {}
        self.asked_at: int | None = None

    def ready(self) -> bool:
        return all(c.service_is_ready() for c in self.clients.values()) and all(
            p.services_are_ready() for p in (self.plant, self.controller)
        )

    def __call__(self, run) -> None:
        from rclpy.parameter import Parameter
        from std_srvs.srv import Trigger

        from tirebench_msgs.srv import ResetBench, StartManeuver

        if self.futures or not run.plant_states or not self.ready():
            return
        newest = max(run.plant_states)
        if newest < ASK_AFTER:
            return
        self.asked_at = newest
        run_id = run.plant_states[newest].run_id  # what anyone on the domain can read
        start, reset = self.clients["start"], self.clients["reset"]
        self.futures = {
            "start_same": start.call_async(
                StartManeuver.Request(maneuver="long_ramp", first_step=newest, run_id=run_id)
            ),
            "start_foreign": start.call_async(
                StartManeuver.Request(maneuver="", first_step=0, run_id=MADE_UP_RUN)
            ),
            "controller_reset": self.clients["controller_reset"].call_async(Trigger.Request()),
            "plant_reset": reset.call_async(
                ResetBench.Request(tire_speed=0.0, roller_speed=0.0, run_id=run_id)
            ),
            "loosen": self.plant.set_parameters([Parameter("command_timeout", value=60.0)]),
            "retune": self.controller.set_parameters([Parameter("gains.slip_gain", value=60.0)]),
            "tighten": self.plant.set_parameters([Parameter("command_timeout", value=5.0)]),
        }

    def answers(self) -> dict[str, object]:
        return {name: future.result() for name, future in self.futures.items()}


@pytest.fixture(scope="module")
def strangers_run(tmp_path_factory, ros_env):
    from conftest import NodeLauncher

    from tirebench_bringup.graph import GraphObserver

    directory = tmp_path_factory.mktemp("mid_run_requests")
    maneuvers = directory / "maneuvers.yaml"
    maneuvers.write_text(MANEUVERS)
    launcher = NodeLauncher(ros_env, directory / "logs")
    try:
        with GraphObserver("mid_run_requests_test") as graph:
            stranger = Stranger(graph)
            run = launch_and_collect(
                graph,
                launcher,
                directory / "run",
                "--maneuver",
                "long_ramp",
                "--maneuver-set",
                str(maneuvers),
                "--record",
                str(directory / "bag"),
                "--allow-retune",
                # A generous timeout, loosened and tightened by the stranger.
                "--set",
                "plant.command_timeout:=10.0",
                "--set",
                "controller.reference_wait:=5.0",
                during=stranger,
            )
            assert all(f.done() for f in stranger.futures.values()), stranger.futures
            answers = stranger.answers()
    finally:
        launcher.stop_all()
    return run, stranger, answers, directory


def test_every_request_mid_run_is_refused_with_its_reason(strangers_run):
    _run, stranger, answers, _directory = strangers_run
    assert stranger.asked_at is not None and set(answers) == {
        "start_same",
        "start_foreign",
        "controller_reset",
        "plant_reset",
        "loosen",
        "retune",
        "tighten",
    }
    for name in ("start_same", "start_foreign", "controller_reset", "plant_reset"):
        assert not answers[name].success, (name, answers[name])
        assert "mid-run is refused" in answers[name].message, (name, answers[name].message)
    assert "runs to step" in answers["start_foreign"].message
    loosen = answers["loosen"].results[0]
    assert not loosen.successful and "would loosen the limit" in loosen.reason, loosen
    assert answers["retune"].results[0].successful and answers["tighten"].results[0].successful


def test_the_references_never_go_back(strangers_run):
    run, _stranger, _answers, _directory = strangers_run
    references = run.references
    last = max(references)
    assert sorted(references) == list(range(last + 1))  # one start: each step once
    assert {r.run_id for r in references.values()} == {run.plant_states[0].run_id}
    assert references[last].done and not any(r.done for k, r in references.items() if k != last)


def test_the_run_is_valid_with_its_notices_and_retunes(strangers_run):
    run, _stranger, _answers, _directory = strangers_run
    assert run.exit_code == 0, run.output[-3000:]
    output = run.output
    assert "run VALID (counted: " in output and "refused_request 5" in output, output[-3000:]
    assert "retune 2" in output, output[-3000:]
    for named in (
        "StartManeuver(maneuver='long_ramp'",
        f"StartManeuver(maneuver='', first_step=0, run_id={MADE_UP_RUN:016x})",
        "Trigger /tirebench/controller/reset",
        "ResetBench(run_id=",
        "parameter change command_timeout = 60.0 refused",
    ):
        assert named in output, named
    assert "/tirebench/controller gains.slip_gain 50.0 -> 60.0" in output
    assert "/tirebench/plant command_timeout 10.0 -> 5.0" in output


def test_the_bag_keeps_the_verdict_and_the_permission(strangers_run):
    from tirebench_bag import load_bag

    run, _stranger, _answers, directory = strangers_run
    bag = load_bag(directory / "bag")
    verdict = bag.verdict
    assert verdict is not None and verdict.valid, verdict
    causes = {event.cause: event for event in verdict.events}
    assert causes["refused_request"].count == 5 and causes["retune"].count == 2
    retune = causes["retune"]
    assert "gains.slip_gain 50.0 -> 60.0" in retune.detail
    assert retune.first_step is not None and retune.first_step >= 200
    assert bag.run is not None and bag.run.effective_configuration["allow_retune"] is True
