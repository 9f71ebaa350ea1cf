"""``tirebench doctor realtime`` (issue 28): what it prints follows what was measured.

A fake measurement source stands for the PC: its facts, timer latencies and ping-pong runs are
chosen here, so the largest rate held, the missing options and the cache's content are known
without measuring anything.  One test (``ros``) runs the real source end to end at 100 Hz.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from tirebench_bag.run_metadata import RunMetadata
from tirebench_bringup import realtime_doctor
from tirebench_bringup.effective_parameters import write_effective_configuration
from tirebench_bringup.launch_config import LaunchConfig
from tirebench_bringup.machine_check import (
    Latency,
    PingPongRun,
    PlatformFacts,
    TimerLatency,
    percentile,
)
from tirebench_bringup.platform_facts import preemption_model
from tirebench_bringup.realtime_doctor_cache import (
    CACHE_DIR_ENV,
    cache_file,
    cached_machine_check,
    machine_check_record,
    machine_key,
    write_machine_check,
)

STOCK = PlatformFacts(
    hostname="lab-pc",
    kernel_release="6.1.0-18-amd64",
    kernel_version="#1 SMP PREEMPT_DYNAMIC Debian 6.1.76-1",
    preempt_rt=False,
    preemption="PREEMPT_DYNAMIC",
    cpu_count=4,
    isolated_cpus="",
    nohz_full_cpus="",
    fifo_permitted=True,
    fifo_detail="root; RLIMIT_RTPRIO 0",
    mlock_permitted=True,
    mlock_detail="root: RLIMIT_MEMLOCK 8 MiB does not bind",
    rt_runtime_us=950_000,
    rt_period_us=1_000_000,
    niceness=0,
)
LAB = replace(
    STOCK,
    kernel_version="#1 SMP PREEMPT_RT Debian 6.1.76-1",
    preempt_rt=True,
    preemption="PREEMPT_RT",
    isolated_cpus="2-3",
    nohz_full_cpus="2-3",
)


def _run(
    policy: str, rate: float, late: int, timed_out: int = 0, unanswered: int = 0
) -> PingPongRun:
    samples = round(2 * rate)  # 2 s runs
    trip = Latency(samples - unanswered, 400.0, 600.0 + late, 900.0 + 10 * late, 5000.0)
    return PingPongRun(policy, rate, samples, late, timed_out, unanswered, trip)


# At 1 kHz 2 000 samples: 1 % is 20.  Held: fifo 500 (19 late) and both at 200 Hz; fifo 1000
# has one timed-out tick, normal 500 a sample unanswered, normal 1000 exactly 1 % late.
RUNS = (
    _run("normal", 1000, late=20),
    _run("fifo", 1000, late=2, timed_out=1),
    _run("normal", 500, late=3, unanswered=1),
    _run("fifo", 500, late=9),
    _run("normal", 200, late=0),
    _run("fifo", 200, late=0),
)


class FakeSource:
    """A PC whose figures the test chose; it records what it was asked."""

    def __init__(self, facts: PlatformFacts, runs: Sequence[PingPongRun]) -> None:
        self.facts = facts
        self.runs = list(runs)
        self.timer_asks: list[tuple[str, float, float]] = []
        self.ping_pong_asks: list[tuple[tuple[str, ...], tuple[float, ...], float]] = []

    def platform(self) -> PlatformFacts:
        return self.facts

    def timer_latency(self, policy: str, rate_hz: float, seconds: float) -> TimerLatency:
        self.timer_asks.append((policy, rate_hz, seconds))
        late = Latency(
            round(rate_hz * seconds), 5.0, 20.0 if policy == "fifo" else 80.0, 150.0, 900.0
        )
        return TimerLatency(policy, rate_hz, late)

    def ping_pong(
        self, policies: Sequence[str], rates: Sequence[float], seconds: float
    ) -> list[PingPongRun]:
        self.ping_pong_asks.append((tuple(policies), tuple(rates), seconds))
        return [r for r in self.runs if r.policy in policies and r.rate_hz in rates]


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    directory = tmp_path / "cache"
    monkeypatch.setenv(CACHE_DIR_ENV, str(directory))
    return directory


def _doctor(
    capsys: pytest.CaptureFixture[str], source: FakeSource | None, *args: str
) -> tuple[int, str, str]:
    code = realtime_doctor.main(["realtime", *args], source=source)
    out, err = capsys.readouterr()
    return code, out, err


def _row(out: str, policy: str, rate: int) -> list[str]:
    rows = [
        line.split()
        for line in out.splitlines()
        if line.split()[:2] == [policy, str(rate)] and len(line.split()) == 10
    ]
    assert len(rows) == 1, out
    return rows[0]


def test_the_report_follows_the_measurements(capsys, cache) -> None:
    source = FakeSource(STOCK, RUNS)
    code, out, _ = _doctor(capsys, source)
    assert code == 0, out
    # Both policies asked (fifo permitted), at the three default rates; the timer at 1 kHz.
    assert source.ping_pong_asks == [(("normal", "fifo"), (1000.0, 500.0, 200.0), 2.0)]
    assert [(p, r) for p, r, _ in source.timer_asks] == [("normal", 1000.0), ("fifo", 1000.0)]
    # Each run's row: samples, late, late %, timed out, unanswered, rtt p50/p99, held.
    assert _row(out, "normal", 1000) == [
        "normal",
        "1000",
        "2000",
        "20",
        "1.00",
        "0",
        "0",
        "620",
        "1100",
        "no",
    ]
    assert _row(out, "fifo", 1000)[-5:] == ["1", "0", "602", "920", "no"]  # a timed-out tick
    assert _row(out, "normal", 500)[5:7] == ["0", "1"] and _row(out, "normal", 500)[-1] == "no"
    assert _row(out, "fifo", 500)[3:5] == ["9", "0.90"] and _row(out, "fifo", 500)[-1] == "yes"
    assert "largest rate held: 500 Hz under fifo" in out
    assert "the largest of the measured rates (1000, 500, 200 Hz)" in out
    timer_rows = {
        words[0]: words[1:]
        for words in map(str.split, out.splitlines())
        if words[:1] in (["normal"], ["fifo"]) and len(words) == 6
    }
    assert timer_rows == {
        "normal": ["1000", "5", "80", "150", "900"],
        "fifo": ["1000", "5", "20", "150", "900"],
    }
    missing = out.split("missing for real time:")[1]
    assert "no PREEMPT_RT kernel (this one: PREEMPT_DYNAMIC)" in missing
    assert "no isolated cores" in missing and "no nohz_full cores" in missing
    assert "SCHED_FIFO" not in missing and "memory lock" not in missing
    assert "RT throttling   on (real-time tasks get at most 95% of each core)" in out


def test_without_fifo_only_normal_is_measured_and_the_permission_is_named(capsys, cache) -> None:
    facts = replace(
        LAB,
        fifo_permitted=False,
        fifo_detail="a thread was refused: EPERM; RLIMIT_RTPRIO 0; not root",
    )
    facts = replace(
        facts, mlock_permitted=False, mlock_detail="RLIMIT_MEMLOCK 8 MiB: a bare interpreter fits"
    )
    source = FakeSource(facts, RUNS)
    code, out, _ = _doctor(capsys, source)
    assert code == 0
    assert source.ping_pong_asks[0][0] == ("normal",)
    assert [p for p, _, _ in source.timer_asks] == ["normal"]
    # normal held only 200 Hz (1000: 1 % late exactly; 500: a sample unanswered).
    assert "largest rate held: 200 Hz under normal" in out
    missing = [
        line.strip()
        for line in out.split("missing for real time:")[1].split("\n\n")[0].strip().splitlines()
    ]
    assert missing == [
        "- SCHED_FIFO not permitted (a thread was refused: EPERM; RLIMIT_RTPRIO 0; not root): "
        "run as root or set RLIMIT_RTPRIO (rtprio 95 for the user's group in "
        "/etc/security/limits.d/)",
        "- memory lock not available (RLIMIT_MEMLOCK 8 MiB: a bare interpreter fits): memlock "
        "unlimited in /etc/security/limits.d/ (or root)",
    ]


def test_a_single_rate_none_held_and_a_failed_run(capsys, cache) -> None:
    failed = PingPongRun("fifo", 300, 0, 0, 0, 0, Latency(), "ping (fifo) said nothing for 17 s")
    source = FakeSource(LAB, [_run("normal", 300, late=7, timed_out=2), failed])
    code, out, _ = _doctor(capsys, source, "--rate", "300", "--seconds", "1.5")
    assert code == 1  # a measurement could not be made: the exit status says so
    assert source.ping_pong_asks == [(("normal", "fifo"), (300.0,), 1.5)]
    assert [(r, s) for _, r, s in source.timer_asks] == [(300.0, 1.0), (300.0, 1.0)]
    assert "largest rate held: none measured (below 300 Hz)" in out
    assert "fifo at 300 Hz: ping (fifo) said nothing for 17 s" in out
    assert "missing for real time: nothing" in out


def test_the_check_is_cached_per_machine_and_read_back(capsys, cache) -> None:
    assert cached_machine_check() is None
    code, _, err = _doctor(capsys, None, "--cached")
    assert code == 1 and "no check cached for" in err and str(cache) in err

    code, out, _ = _doctor(capsys, FakeSource(STOCK, RUNS))
    assert code == 0
    path = cache_file(machine_key(), cache)
    assert f"cached for this machine in {path}" in out
    stored = json.loads(path.read_text())
    key = machine_key()
    assert (stored["hostname"], stored["machine_id"], stored["kernel_release"]) == (
        key.hostname, key.machine_id, key.kernel_release,
    )  # fmt: skip
    check = cached_machine_check()
    assert check is not None
    assert check.ping_pong == RUNS and check.platform == STOCK
    assert (check.held.rate_hz, check.held.policy) == (500, "fifo")
    assert check.date == stored["date"] and check.date[:4].isdigit()

    code, cached_out, _ = _doctor(capsys, None, "--cached")
    assert code == 0
    assert cached_out.startswith("tirebench doctor realtime (cached): ")
    assert "largest rate held: 500 Hz under fifo" in cached_out
    # The measured report and the cached one are the same text but for the header's mark.
    _, header, body = out.split("\n", 2)
    cached_header, cached_body = cached_out.split("\n", 1)
    assert header.replace(":", " (cached):", 1) == cached_header
    assert body.split("\n\ncached for")[0] == cached_body.rstrip("\n")

    # Another machine's entry under this key's name is refused, not shown as this machine's.
    stored["kernel_release"] = "another"
    path.write_text(json.dumps(stored))
    assert cached_machine_check() is None
    code, _, err = _doctor(capsys, None, "--cached")
    assert code == 1 and "another machine or kernel" in err


def test_a_real_time_launch_records_the_cached_figures_or_their_absence(cache, tmp_path) -> None:
    config = LaunchConfig(mode="realtime", maneuver="constant")

    def recorded() -> dict[str, object]:
        text = write_effective_configuration(config, tmp_path / "run").read_text()
        configuration = RunMetadata(configuration=text).effective_configuration
        assert isinstance(configuration["machine_check"], dict)
        return configuration["machine_check"]

    assert recorded()["cached"] is False
    check = realtime_doctor.run_machine_check(
        FakeSource(STOCK, RUNS), (1000, 500, 200), 2.0, machine_key()
    )
    write_machine_check(check)
    figures = recorded()
    assert figures == machine_check_record(check)
    assert (figures["cached"], figures["held_rate_hz"], figures["held_policy"]) == (
        True,
        500,
        "fifo",
    )
    by_run = {(run["policy"], run["rate_hz"]): run for run in figures["ping_pong"]}
    assert by_run[("fifo", 1000)]["late_share"] == pytest.approx(2 / 2000)
    assert by_run[("fifo", 1000)]["timed_out"] == 1
    lockstep = write_effective_configuration(replace(config, mode="lockstep"), tmp_path / "lock")
    assert "machine_check" not in yaml.safe_load(lockstep.read_text())


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--rate", "0"], "--rate 0"),
        (["--rate", "20000"], "--rate 20000"),
        (["--seconds", "60"], "--seconds 60"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, cache, args, named) -> None:
    source = FakeSource(STOCK, RUNS)
    code, out, err = _doctor(capsys, source, *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith(
        f"tirebench doctor realtime: {named}: allowed are"
    )
    assert source.timer_asks == [] and source.ping_pong_asks == []


def test_percentiles_are_numpy_s() -> None:
    values = sorted(np.random.default_rng(28).exponential(size=777).tolist())
    for q in (0, 1, 50, 99, 99.9, 100):
        assert percentile(values, q) == pytest.approx(np.percentile(values, q), rel=1e-12)
    latency = Latency.of([3e-6, 1e-6, 2e-6])
    assert (latency.count, latency.min_us, latency.p50_us, latency.max_us) == pytest.approx(
        (3, 1, 2, 3)
    )


def test_the_preemption_model_is_read_from_every_source() -> None:
    assert preemption_model("#1 SMP PREEMPT_RT Tue", "quiet", "", "") == (True, "PREEMPT_RT")
    assert preemption_model(
        "#1 SMP PREEMPT_DYNAMIC", "ro preempt=none", "none voluntary (full)", ""
    )[1] == ("PREEMPT_DYNAMIC, preempt=none, active: full")
    assert preemption_model("#1 SMP", "", "", "1") == (True, "no PREEMPT in uname -v")


@pytest.mark.ros
def test_the_real_source_runs_end_to_end_at_100_hz(capsys, cache) -> None:
    """The PC's own processes: facts, timer, a paced ping-pong under each policy, the cache."""
    code, out, _ = _doctor(capsys, None, "--rate", "100", "--seconds", "0.5")
    check = cached_machine_check()
    assert check is not None, out
    assert code == 0, out  # every measurement ran (a failed one says why in the report)
    policies = ["normal", "fifo"] if check.platform.fifo_permitted else ["normal"]
    assert [t.policy for t in check.timer] == policies
    for timer in check.timer:
        # clock_nanosleep to an absolute deadline never returns before it.
        assert timer.lateness.count == 50 and timer.lateness.min_us >= 0, timer
    assert [(r.policy, r.rate_hz, r.samples) for r in check.ping_pong] == [
        (p, 100, 50) for p in policies
    ]
    for run in check.ping_pong:
        # Every answer found its sample (reliable DDS); at 100 Hz on a loaded 2-core machine a
        # few may still be in flight after the drain, and lateness is the load's to decide.
        assert run.round_trip.count == run.samples - run.unanswered and run.unanswered <= 5, run
        assert 0 < run.round_trip.min_us <= run.round_trip.p50_us < 1e6, run
