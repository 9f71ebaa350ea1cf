"""The launcher's real-time options become each node's ``rt_*`` parameters (issue 18)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tirebench_bringup import launcher, node_assignments
from tirebench_bringup.launch_config import LaunchConfig
from tirebench_bringup.launcher import LaunchError, build_parser, config_from_args


def config(*argv: str) -> LaunchConfig:
    return config_from_args(build_parser().parse_args(list(argv)))


def assignments(c: LaunchConfig, node: str) -> list[str]:
    return [
        a for a in node_assignments.launcher_assignments(c, node, Path("bench.yaml")) if "rt_" in a
    ]


def test_no_option_asks_nothing():
    c = config()
    for node in ("plant", "driver", "trajectory", "controller", "recorder", "live_view"):
        assert assignments(c, node) == []


def test_every_option_reaches_the_nodes_it_is_for():
    c = config(
        "--rt-policy",
        "fifo",
        "--cpu",
        "plant=0,controller=1,trajectory=1,recorder=0+1",
        "--mlock",
        "--gc",
        "manual",
    )
    control = ["rt_policy:=fifo", "rt_priority:=10", "rt_mlock:=true", "rt_gc:=manual"]
    assert assignments(c, "plant") == control + ["rt_cpus:='0'"]
    assert assignments(c, "driver") == control + ["rt_cpus:='0'"]  # the plant's place
    assert assignments(c, "controller") == control + ["rt_cpus:='1'"]
    # The recorder one priority below the control path, no memory lock, no gc mode.
    assert assignments(c, "recorder") == ["rt_policy:=fifo", "rt_priority:=9", "rt_cpus:='0+1'"]
    assert assignments(c, "live_view") == []
    assert node_assignments.support_priority(c) == 9


def test_other_policy_has_no_priority_and_no_support_roles():
    c = config("--rt-policy", "other")
    assert assignments(c, "plant") == ["rt_policy:=other", "rt_priority:=0"]
    assert assignments(c, "recorder") == []


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--rt-policy", "fifo", "--rt-priority", "0"), "outside 1–99"),
        (("--rt-policy", "other", "--rt-priority", "5"), "needs policy fifo or rr"),
        (("--rt-priority", "5"), "needs policy fifo or rr"),
        (("--cpu", "plant=zero"), "not a core number"),
        (("--cpu", "motor=1"), "ROLE one of plant"),
    ],
)
def test_bad_options_stop_the_launch_with_what_is_allowed(argv, message):
    with pytest.raises(LaunchError, match=message) as caught:
        config(*argv)
    assert caught.value.exit_code == launcher.EXIT_USAGE
