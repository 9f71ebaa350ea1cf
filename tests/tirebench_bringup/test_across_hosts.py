"""The bench across hosts: plant, controller and recorder/launcher on hosts of their own (issue 23).

Three network namespaces on one switch (:mod:`netns_support`): ``plant`` runs
the plant, ``ctl`` the controller, ``rec`` the launcher, the trajectory and the
recorder.  The launcher runs in ``rec`` and starts the other two through
``--host-prefix NAME='ip netns exec NS'``; DDS goes over the veth links only
(UDPv4, shared memory off, unicast discovery by ROS_STATIC_PEERS).

One launch per assertion group: a clean run and a run with 1 % loss on the
controller's link (both compared signal for signal with one single-host run of
the same maneuver), and a run whose controller link goes down mid-run.  The
bags are read back with rosbags and mcap.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import netns_support
import pytest
import yaml

pytestmark = pytest.mark.ros

NS = "/tirebench/"
COMPARED_TOPICS = (
    NS + "plant_state",
    NS + "reference",
    NS + "motor_command",
    NS + "controller_state",
    "/clock",
)
#: Fields that name the run, not the bench: different in every run by design (the command's
#: authentication code too: each run has its own key).
IDENTITY_FIELDS = ("run_id", "sample_token", "mac")
LAUNCH_TIMEOUT = 90.0  # [s] a launch that has not ended by then is killed (the test fails)
COMMAND_TIMEOUT = 0.5  # [s] the plant's lockstep command timeout (plant_node.py, default)


@dataclass
class Net:
    hosts: netns_support.TestHosts
    guard: netns_support.OwnNamespaceCounter
    domain_id: int
    tirebench: str


@dataclass
class Launched:
    code: int
    output: str
    bag: Path
    counters_before: dict[str, dict[str, int]]
    counters_after: dict[str, dict[str, int]]
    acted_at: float | None = None  # time.time() of the fault, if any
    dropped: int = 0


@pytest.fixture(scope="module")
def net(tmp_path_factory) -> Any:
    from tirebench_bringup.node_process import find_executable
    from tirebench_bringup.ros_environment import claim_domain_id

    reason = netns_support.unavailable_reason()
    if reason is not None:
        pytest.skip(f"hosts of the test's own cannot be made here: {reason}")
    if netns_support.ensure_nft() is None:
        pytest.skip("no nft (Debian's nftables could not be installed): no loss rule, no counter")
    claim = claim_domain_id()
    guard = None
    try:
        with netns_support.test_hosts(
            ["plant", "ctl", "rec"], tmp_path_factory.mktemp("hosts")
        ) as hosts:
            guard = netns_support.OwnNamespaceCounter()
            yield Net(
                hosts,
                guard,
                claim.domain_id,
                str(find_executable("tirebench_bringup", "tirebench")),
            )
    finally:
        if guard is not None:
            guard.close()
        claim.release()


def launch_on_hosts(
    net: Net,
    tmp_path: Path,
    maneuver_args: list[str],
    fault: Callable[[], None] | None = None,
    fault_after: float = 1.0,
) -> Launched:
    """``tirebench launch`` on host ``rec``, plant on ``plant``, controller on ``ctl``;
    ``fault`` is called ``fault_after`` seconds after the maneuver started."""
    from tirebench_bringup.node_process import NodeProcess

    hosts = net.hosts.hosts
    bag = tmp_path / "bag"
    env = dict(os.environ)
    env.update(net.hosts.ros_settings(net.domain_id))
    command = [
        *hosts["rec"].prefix,
        net.tirebench,
        "launch",
        *maneuver_args,
        "--record",
        str(bag),
        "--run-dir",
        str(tmp_path / "run"),
        "--discovery-range",
        "subnet",
        "--static-peers",
        net.hosts.static_peers(),
        "--host",
        "plant=plant",
        "--host",
        "controller=ctl",
        "--host-prefix",
        f"plant={shlex.join(hosts['plant'].prefix)}",
        "--host-prefix",
        f"ctl={shlex.join(hosts['ctl'].prefix)}",
        "--timeout",
        "60",
    ]
    before = {name: net.hosts.counters(name) for name in hosts}
    process = NodeProcess.start("launch", command, tmp_path / "launch.log", env=env)
    acted_at = None
    try:
        deadline = time.monotonic() + LAUNCH_TIMEOUT
        started_at = None
        while process.is_running() and time.monotonic() < deadline:
            if fault is not None and acted_at is None:
                if started_at is None and re.search(r"maneuver '\w+' started", process.log_text()):
                    started_at = time.monotonic()
                if started_at is not None and time.monotonic() - started_at >= fault_after:
                    acted_at = time.time()
                    fault()
            time.sleep(0.02)
        code = process.wait(1.0)
        assert code is not None, f"launch did not end in {LAUNCH_TIMEOUT} s:\n{process.log_text()}"
    finally:
        process.stop()
    after = {name: net.hosts.counters(name) for name in hosts}
    return Launched(code, process.log_text(), bag, before, after, acted_at)


def bag_signals(bag: Path) -> dict[tuple[str, int], dict[str, float]]:
    """(topic, step) -> every numeric field of that message, read with rosbags."""
    from rosbags.highlevel import AnyReader

    out: dict[tuple[str, int], dict[str, float]] = {}
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic in COMPARED_TOPICS]
        for connection, _t, raw in reader.messages(connections):
            message = reader.deserialize(raw, connection.msgtype)
            values: dict[str, float] = {}
            _flatten(message, "", values)
            if connection.topic == "/clock":
                step = round((values["clock.sec"] * 1e9 + values["clock.nanosec"]) / 1e6)
            else:
                step = int(values["step"])
            key = (connection.topic, step)
            assert key not in out, f"{key} twice in {bag}"
            out[key] = values
    return out


def _flatten(message: Any, prefix: str, out: dict[str, float]) -> None:
    for name in getattr(message, "__dataclass_fields__", {}):
        if name in IDENTITY_FIELDS or name == "__msgtype__":
            continue
        value = getattr(message, name)
        if isinstance(value, bool | int | float):
            out[prefix + name] = float(value)
        elif hasattr(value, "__dataclass_fields__"):
            _flatten(value, f"{prefix}{name}.", out)


def assert_same_signals(got: Path, expected: Path) -> int:
    """Every message of ``expected`` is in ``got`` with every field within 1e-9; returns steps."""
    a, b = bag_signals(got), bag_signals(expected)
    assert set(a) == set(b), sorted(set(a) ^ set(b))[:10]
    worst = (0.0, "")
    for key, values in b.items():
        assert set(a[key]) == set(values), key
        for name, value in values.items():
            other = a[key][name]
            if math.isnan(value) and math.isnan(other):
                continue
            difference = abs(other - value)
            if difference > worst[0]:
                worst = (difference, f"{key} {name}")
    assert worst[0] <= 1e-9, worst
    return len([k for k in b if k[0] == NS + "plant_state"])


def verdict_of(bag: Path) -> dict[str, str]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:  # metadata.yaml as rosbag2 reads it: the bag was closed
        return dict(reader.storage.metadata.custom or {})


# -- the runs -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def single_host_bag(tmp_path_factory, short_maneuver_file, ros_env) -> Path:
    """The same maneuver on this machine's loopback, the usual way: the reference."""
    from tirebench_bringup.node_process import find_executable

    directory = tmp_path_factory.mktemp("single")
    result = subprocess.run(
        [
            str(find_executable("tirebench_bringup", "tirebench")),
            "launch",
            "--maneuver",
            "short_ramp",
            "--maneuver-set",
            str(short_maneuver_file),
            "--record",
            str(directory / "bag"),
            "--run-dir",
            str(directory / "run"),
        ],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=LAUNCH_TIMEOUT,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return directory / "bag"


@pytest.fixture(scope="module")
def clean_run(net, tmp_path_factory, short_maneuver_file) -> Launched:
    return launch_on_hosts(
        net,
        tmp_path_factory.mktemp("clean"),
        ["--maneuver", "short_ramp", "--maneuver-set", str(short_maneuver_file)],
    )


@pytest.fixture(scope="module")
def lossy_run(net, tmp_path_factory, short_maneuver_file) -> Launched:
    net.hosts.drop_share("ctl", 1)
    try:
        run = launch_on_hosts(
            net,
            tmp_path_factory.mktemp("lossy"),
            ["--maneuver", "short_ramp", "--maneuver-set", str(short_maneuver_file)],
        )
        run.dropped = net.hosts.dropped("ctl")
    finally:
        net.hosts.remove_loss("ctl")
    return run


@pytest.fixture(scope="module")
def link_down_run(net, tmp_path_factory) -> Launched:
    # The 10 s ramp: the run is cut 1 s in, so its length costs nothing.
    return launch_on_hosts(
        net,
        tmp_path_factory.mktemp("down"),
        ["--maneuver", "ramp"],
        fault=lambda: net.hosts.link_down("ctl"),
        fault_after=1.0,
    )


# -- the tests ------------------------------------------------------------------------------------
def test_nodes_ran_on_their_hosts_and_the_ramp_equals_the_single_host_run(
    clean_run, single_host_bag
):
    assert clean_run.code == 0, clean_run.output
    assert "started plant on host plant: ip netns exec" in clean_run.output
    assert "started controller on host ctl: ip netns exec" in clean_run.output
    assert "run VALID" in clean_run.output, clean_run.output
    steps = assert_same_signals(clean_run.bag, single_host_bag)
    assert steps == 602  # 0.6 s at 1 ms: states 0..600 and the one after the last command
    assert verdict_of(clean_run.bag)["tirebench.verdict"] == "true"


def test_one_percent_loss_keeps_lockstep_exact_and_loses_no_recorded_message(
    lossy_run, single_host_bag
):
    assert lossy_run.code == 0, lossy_run.output
    assert lossy_run.dropped > 0  # the rule did drop packets of this run
    assert_same_signals(lossy_run.bag, single_host_bag)  # every message, every field
    custom = verdict_of(lossy_run.bag)
    assert custom["tirebench.verdict"] == "true", custom
    assert "missed_message" not in custom.get("tirebench.verdict.invalidating", "")


def test_a_link_down_mid_run_is_zero_volts_an_invalid_run_naming_the_link_and_a_closed_bag(
    link_down_run,
):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    run = link_down_run
    assert run.acted_at is not None, run.output
    assert run.code == 4, run.output
    assert "network_link_lost" in run.output and "host 'ctl'" in run.output, run.output
    custom = verdict_of(run.bag)
    assert custom["tirebench.verdict"] == "false"
    invalidating = custom["tirebench.verdict.invalidating"].split(",")
    assert "network_link_lost" in invalidating and "command_timeout" in invalidating, custom
    events = yaml.safe_load(custom["tirebench.verdict.events"])
    (lost,) = [e for e in events if e["cause"] == "network_link_lost"]
    assert "link to host 'ctl' was lost" in lost["detail"], lost
    # The plant's states as recorded: the controller's last answer, then 0 V one timeout later.
    with AnyReader([run.bag]) as reader:
        connections = [c for c in reader.connections if c.topic == NS + "plant_state"]
        states = [
            (t * 1e-9, reader.deserialize(raw, c.msgtype))
            for c, t, raw in reader.messages(connections)
        ]
    first = next(i for i, (_t, s) in enumerate(states) if s.command_timeout)
    (t_answered, answered), (t_zero, zero) = states[first - 1], states[first]
    assert answered.step > 0  # the run was under way when the link went down
    # The last answered step was before the link went; the recorder's receive time can lag a
    # publication by its own scheduling on a loaded machine (hence the 0.3 s).
    assert t_answered <= run.acted_at + 0.3
    # 0 V within the command timeout of the link going down (plus that delivery lag).
    assert run.acted_at < t_zero <= run.acted_at + COMMAND_TIMEOUT + 0.3, t_zero - run.acted_at
    assert zero.applied_voltage == 0.0 and zero.step == answered.step + 1
    # The plant waited one command timeout for the answer to the last state, then ran 0 V (as
    # the recorder received them: the delivery of two samples may differ by a few ms either way).
    waited = t_zero - t_answered
    assert COMMAND_TIMEOUT - 0.05 <= waited <= COMMAND_TIMEOUT + 0.25, waited
    # The missed steps are counted: the verdict's count is the plant's own counter.
    (timeouts,) = [e for e in events if e["cause"] == "command_timeout"]
    assert timeouts["count"] == states[-1][1].timed_out_steps >= 1
    assert timeouts["first_step"] == zero.step
    with open(next(run.bag.glob("*.mcap")), "rb") as stream:  # a complete MCAP: summary, verdict
        reader = make_reader(stream)
        assert reader.get_summary() is not None
        records = [r for r in reader.iter_metadata() if r.name == "tirebench_verdict"]
    assert records and records[-1].metadata["valid"] == "false"


def test_the_traffic_stayed_inside_the_test_hosts(net, clean_run, lossy_run, link_down_run):
    for run in (clean_run, lossy_run):
        rose = {
            name: run.counters_after[name]["rx_packets"] - run.counters_before[name]["rx_packets"]
            for name in run.counters_after
        }
        # Every step crosses each link: state to the controller and the recorder, command back.
        assert all(count >= 600 for count in rose.values()), rose
    assert net.guard.packets() == 0  # not one 198.18.0.0/15 packet in the machine's namespace
