"""The run verdict's policy (tirebench_bringup.verdict), without ROS: rules, shares, records, first
steps."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from tirebench_bringup.verdict import POLICY, EventCollector, RunEvent, Verdict, judge


def plant(step: int, **flags) -> SimpleNamespace:
    values = dict(
        step=step,
        current=0.5,
        tire_speed=50.0,
        roller_speed=16.0,
        over_current_tripped=False,
        over_speed_tripped=False,
        emergency_stop_latched=False,
        command_timeout=False,
        voltage_clipped=False,
        command_rejected=False,
        timed_out_steps=0,
        clipped_commands=0,
        rejected_commands=0,
    )
    values.update(flags)
    return SimpleNamespace(**values)


def test_every_invalidating_cause_alone_makes_a_run_invalid_and_counted_ones_do_not():
    for cause, rule in POLICY.items():
        verdict = judge([RunEvent(cause, 10, 1)], steps=1000)
        assert verdict.valid is (rule.kind != "invalidates"), cause
        assert verdict.first_invalid_step == (10 if rule.kind == "invalidates" else None)


def test_share_causes_invalidate_only_above_the_share():
    steps = 1000
    assert judge([RunEvent("clipped_command", 5, 10)], steps, max_share=0.01).valid  # exactly 1 %
    late = judge([RunEvent("late_command", 5, 11)], steps, max_share=0.01)
    assert (
        not late.valid and late.invalidating == ("late_command",) and late.first_invalid_step == 5
    )
    assert judge([RunEvent("late_command", 5, 11)], steps, max_share=0.02).valid
    with pytest.raises(ValueError, match="max_share"):
        judge([], steps, max_share=1.5)
    with pytest.raises(ValueError, match="unknown run event cause"):
        RunEvent("gremlins")


def test_the_record_round_trips_and_the_custom_data_says_valid():
    verdict = judge(
        [
            RunEvent("over_current_trip", 3083, 17, value=0.93, limit=0.9),
            RunEvent("clipped_command", 12, 2),
        ],
        steps=10_000,
        source="test",
    )
    again = Verdict.from_record(verdict.to_record())
    assert again == verdict
    custom = verdict.to_custom_data()
    assert custom["tirebench.verdict"] == "false"
    assert Verdict.from_custom_data(custom) == verdict
    assert verdict.headline() == "run INVALID: over_current_trip at step 3083"
    with pytest.raises(ValueError):
        Verdict.from_record({"valid": "maybe"})


def test_two_sources_of_one_cause_merge_to_the_earliest_step():
    verdict = judge(
        [RunEvent("node_died", 40, 1, detail="controller"), RunEvent("node_died", 35, 1)], 100
    )
    (event,) = verdict.events
    assert event.first_step == 35 and event.count == 1


def test_the_collector_finds_first_steps_values_and_limits():
    collector = EventCollector(last_step=99)
    collector.set_limits(over_current_limit=0.9, tire_speed_limit=200.0, roller_speed_limit=17.0)
    for k in range(0, 30):
        collector.plant_state(plant(k))
    collector.plant_state(plant(30, voltage_clipped=True, clipped_commands=1))
    collector.plant_state(plant(31, clipped_commands=1))
    # A state missed by the collector (32) does not lose the count: the counters are cumulative.
    collector.plant_state(plant(33, command_timeout=True, timed_out_steps=2, clipped_commands=1))
    collector.plant_state(
        plant(
            40, over_speed_tripped=True, roller_speed=17.25, timed_out_steps=2, clipped_commands=1
        )
    )
    collector.plant_state(
        plant(41, over_speed_tripped=True, roller_speed=17.1, timed_out_steps=2, clipped_commands=1)
    )
    collector.plant_state(plant(150, emergency_stop_latched=True))  # after the run: not its event
    collector.controller_state(SimpleNamespace(step=45, input_fault=True))
    collector.controller_state(SimpleNamespace(step=120, input_fault=True))
    events = {e.cause: e for e in collector.events()}
    assert set(events) == {"clipped_command", "command_timeout", "over_speed_trip", "input_fault"}
    assert (events["clipped_command"].first_step, events["clipped_command"].count) == (30, 1)
    assert (events["command_timeout"].first_step, events["command_timeout"].count) == (33, 2)
    trip = events["over_speed_trip"]
    assert (trip.first_step, trip.count, trip.value, trip.limit) == (40, 2, 17.25, 17.0)
    assert (events["input_fault"].first_step, events["input_fault"].count) == (45, 1)
    verdict = collector.verdict(max_share=0.01)
    assert not verdict.valid and verdict.first_invalid_step == 33
    assert set(verdict.invalidating) == {"command_timeout", "over_speed_trip", "input_fault"}


def test_the_drivers_plausibility_flags_are_counted_re_initialising_as_a_share():
    """Hardware PlantState flags (issue 18): a few re-initialising samples are a share, any sample
    from a device streaming far too fast invalidates the run."""
    collector = EventCollector(last_step=999)
    for k in range(1000):
        collector.plant_state(plant(k, speed_estimate_reinitialising=200 <= k < 205))
    events = {e.cause: e for e in collector.events()}
    assert (
        events["speed_estimate_reinitialising"].first_step,
        events["speed_estimate_reinitialising"].count,
    ) == (200, 5)
    assert collector.verdict(max_share=0.01).valid  # 5 of 1000 < 1 %
    assert not collector.verdict(max_share=0.004).valid
    collector.plant_state(plant(600, sample_rate_implausible=True))
    verdict = collector.verdict(max_share=0.01)
    assert not verdict.valid and verdict.invalidating == ("sample_rate_implausible",)


def test_the_verdict_says_whose_commands_were_applied_with_and_without_a_key():
    """Issue 29: several answers for a step name the source applied.  With the run's key only
    the controller's commands were applied (the copycat's are unauthenticated, never applied);
    without one, the first answer of each step was, whoever sent it, and the run carries the
    unauthenticated_run notice — the summary never says "never applied" of an applied one."""
    keyed = EventCollector(last_step=99)
    keyed.set_command_authentication("blake2b-64")
    keyed.plant_state(plant(10, unauthenticated_commands=1, foreign_commands=3))
    keyed.plant_state(plant(11, unauthenticated_commands=2, foreign_commands=3))
    events = {e.cause: e for e in keyed.events()}
    assert set(events) == {"unauthenticated_command", "foreign_command"}
    copycat = events["unauthenticated_command"]
    assert (copycat.first_step, copycat.count) == (10, 2)
    assert "only the run's controller's commands" in copycat.detail
    assert "never applied" in POLICY["unauthenticated_command"].description
    verdict = keyed.verdict()
    assert not verdict.valid and set(verdict.invalidating) == set(events)

    open_run = EventCollector(last_step=99)
    open_run.set_command_authentication("none")
    open_run.set_command_authentication(None)  # no diagnostics since: still known to be none
    open_run.plant_state(plant(20, duplicate_commands=4))
    events = {e.cause: e for e in open_run.events()}
    assert set(events) == {"duplicate_command", "unauthenticated_run"}
    assert "first answer was applied, whichever node sent it" in events["duplicate_command"].detail
    assert "never applied" not in POLICY["duplicate_command"].description
    lines = "\n".join(open_run.verdict().summary_lines())
    assert "[counted] unauthenticated_run" in lines and "[invalidates] duplicate_command" in lines
    clean = EventCollector(last_step=99)
    clean.set_command_authentication("none")
    clean.plant_state(plant(5))
    assert clean.verdict().valid  # a run without a key and without a second source stays valid
