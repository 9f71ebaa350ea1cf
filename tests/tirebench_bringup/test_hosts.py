"""Where nodes run (tirebench_bringup.hosts): ``--host``, ``--host-prefix``, the remote command."""

from __future__ import annotations

import shlex
import subprocess

import pytest

from tirebench_bringup.hosts import PlacementError, lost_link_detail, parse_placement
from tirebench_bringup.launcher import EXIT_USAGE, LaunchError, build_parser, config_from_args

ENV = {
    "ROS_DOMAIN_ID": "57",
    "ROS_STATIC_PEERS": "198.18.23.1;198.18.23.2",
    "FASTRTPS_DEFAULT_PROFILES_FILE": "/tmp/profile with space.xml",
    "HOME": "/root",
}


def test_a_node_on_another_host_runs_through_its_prefix_with_the_graph_settings():
    placement = parse_placement(["controller=ns1"], ["ns1=ip netns exec tbh-1-ctl"])
    command = placement.command_on_host("controller", ["/venv/lib/x/controller_node", "-p"], ENV)
    assert command == [
        "ip",
        "netns",
        "exec",
        "tbh-1-ctl",
        "env",
        "FASTRTPS_DEFAULT_PROFILES_FILE=/tmp/profile with space.xml",
        "ROS_DOMAIN_ID=57",
        "ROS_STATIC_PEERS=198.18.23.1;198.18.23.2",
        "/venv/lib/x/controller_node",
        "-p",
    ]  # HOME is the remote host's own
    # A node not placed runs here, unchanged.
    assert placement.command_on_host("plant", ["plant_node"], ENV) == ["plant_node"]


def test_through_ssh_every_word_is_quoted_for_the_remote_shell():
    placement = parse_placement(["plant=bench"], ["bench=ssh -o BatchMode=yes bench-pc"])
    command = placement.command_on_host("plant", ["plant_node"], ENV)
    assert command[:4] == ["ssh", "-o", "BatchMode=yes", "bench-pc"]
    # The remote shell splits the joined words back into exactly what was meant (';' and ' ').
    remote = " ".join(command[4:])
    assert shlex.split(remote) == [
        "env",
        "FASTRTPS_DEFAULT_PROFILES_FILE=/tmp/profile with space.xml",
        "ROS_DOMAIN_ID=57",
        "ROS_STATIC_PEERS=198.18.23.1;198.18.23.2",
        "plant_node",
    ]
    shell = subprocess.run(["sh", "-c", f"printf '%s\\n' {remote}"], capture_output=True, text=True)
    assert shell.stdout.splitlines()[3] == "ROS_STATIC_PEERS=198.18.23.1;198.18.23.2"


def test_the_command_key_reaches_a_node_on_another_host_through_its_prefix(tmp_path):
    """The launcher hands a keyed node the run's key in its standard input, naming /dev/stdin in
    TIREBENCH_COMMAND_KEY_FILE: the variable travels with the prefixed command, the pipe with the
    prefix's own input (here ``env``, which runs the words as they are, as ``ip netns exec``)."""
    import os
    import sys

    from tirebench_bringup.node_process import NodeProcess
    from tirebench_model.command_authentication import (
        KEY_FILE_VARIABLE,
        STANDARD_INPUT,
        key_text,
        new_key,
    )

    placement = parse_placement(["plant=h"], ["h=env"])
    node = [
        sys.executable,
        "-c",
        "from tirebench_model.command_authentication import key_from_environment as k; "
        "print('key', k().hex())",
    ]
    command = placement.command_on_host("plant", node, {**ENV, KEY_FILE_VARIABLE: STANDARD_INPUT})
    assert f"{KEY_FILE_VARIABLE}={STANDARD_INPUT}" in command
    key = new_key()
    process = NodeProcess.start(
        "plant",
        command,
        tmp_path / "plant.log",
        env={"PATH": os.environ["PATH"]},  # the key's file is named by the prefix's words only
        stdin_data=key_text(key).encode(),
    )
    assert process.wait(60) == 0, process.log_text()
    process.stop()  # reaped, its log closed
    assert f"key {key.hex()}" in process.log_text()
    assert key.hex() not in " ".join(command)  # never on a command line (ps shows those)


@pytest.mark.parametrize(
    ("hosts", "prefixes", "message"),
    [
        (["controller"], [], "expected NODE=HOST"),
        (["observer=a"], ["a=ssh a"], "unknown node 'observer'"),
        (["plant=a", "plant=b"], ["a=ssh a", "b=ssh b"], "plant is already placed on 'a'"),
        (["plant=a"], [], "no --host-prefix a=COMMAND"),
        (["plant=a"], ["a="], "expected HOST=COMMAND"),
        (["plant=a"], ["a=ssh 'a"], "No closing quotation"),
        (["plant=a"], ["a=ssh a", "b=ssh b"], "'b': no --host places a node there"),
    ],
)
def test_bad_placements_say_what_is_wrong(hosts, prefixes, message):
    with pytest.raises(PlacementError, match=message):
        parse_placement(hosts, prefixes)


def test_the_launcher_refuses_hosts_without_subnet_discovery():
    args = build_parser().parse_args(["--host", "plant=a", "--host-prefix", "a=ssh a"])
    with pytest.raises(LaunchError, match="need --discovery-range subnet") as error:
        config_from_args(args)
    assert error.value.exit_code == EXIT_USAGE
    args = build_parser().parse_args(["--static-peers", "198.18.23.1"])
    with pytest.raises(LaunchError, match="--static-peers needs --discovery-range subnet"):
        config_from_args(args)
    args = build_parser().parse_args(
        ["--discovery-range", "subnet", "--host", "plant=a", "--host-prefix", "a=ssh a"]
    )
    assert config_from_args(args).placement.host_of("plant") == "a"


def test_a_lost_lifeline_on_another_host_names_the_link():
    log = (
        "[INFO] ...\n"
        "controller_node: lifeline of launcher run 0123456789abcdef lost (no heartbeat for "
        "0.75 s): stopping\n"
    )
    detail = lost_link_detail("controller", "ctl", log)
    assert detail is not None and "link to host 'ctl' was lost" in detail
    assert lost_link_detail("controller", "ctl", "Traceback ...\nValueError: x\n") is None


def test_a_silent_node_on_another_host_that_stops_on_its_lifeline_is_the_lost_link(tmp_path):
    import io

    from tirebench_bringup.launch_config import LaunchConfig
    from tirebench_bringup.launch_sequence import Launch
    from tirebench_bringup.node_process import NodeProcess
    from tirebench_bringup.verdict import RunEvent

    placement = parse_placement(["controller=ctl"], ["ctl=ip netns exec tbh-1-ctl"])
    launch = Launch(LaunchConfig(placement=placement, run_dir=tmp_path), out=io.StringIO())
    silence = RunEvent("node_died", 42, detail="the controller published no state for 1.5 s")
    launch.processes["controller"] = NodeProcess.start(
        "controller",
        [
            "sh",
            "-c",
            "sleep 0.2; echo 'controller_node: lifeline of launcher run 0123456789abcdef lost "
            "(no heartbeat for 0.75 s): stopping' >&2; exit 1",
        ],
        tmp_path / "stops.log",
    )
    event = launch.silence_on_host(silence)
    assert event.cause == "network_link_lost" and event.first_step == 42
    assert "link to host 'ctl' was lost" in event.detail
    # Still running after the grace: the silence, with its host named.
    launch.processes["controller"] = NodeProcess.start(
        "controller", ["sleep", "10"], tmp_path / "runs.log"
    )
    try:
        event = launch.silence_on_host(silence, grace=0.2)
    finally:
        launch.processes["controller"].stop()
    assert event.cause == "node_died" and "it runs on host 'ctl'" in event.detail
