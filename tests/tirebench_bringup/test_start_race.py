"""One winner in a start race (issue 29): launches in one namespace started 0.1 s, 1 s and 5 s
after a first one; the first completes its run, valid, every later one exits 2 naming it."""

from __future__ import annotations

import re
import time

import pytest

from tirebench_bringup.node_process import find_executable, wait_until

pytestmark = pytest.mark.ros

SHORT_RUN = ("--maneuver", "constant", "--period", "0.01")  # 1 001 steps


def test_the_launch_started_first_runs_and_every_later_one_exits_2(node_launcher, tmp_path):
    """A first launch, and later ones started 0.1 s, 1 s and 5 s after it: at 0.1 s and 5 s with
    this host's claims (the same runtime directory), at 1 s through the graph alone (a runtime
    directory of its own: another user, or another host of a bench on a network).

    Every later one exits 2 with one line naming the first's run; none resets anything; those
    that saw the first's claim on this host start nothing at all.  The first runs its maneuver
    to the end, valid, as if alone."""
    tirebench = str(find_executable("tirebench_bringup", "tirebench"))

    def launch(name: str, env=None):
        command = [tirebench, "launch", *SHORT_RUN, "--run-dir", str(tmp_path / name)]
        return node_launcher.run_command(name, command, env=env)

    elsewhere = dict(node_launcher.env, XDG_RUNTIME_DIR=str(tmp_path / "elsewhere"))
    (tmp_path / "elsewhere").mkdir()
    first = launch("first")
    started = time.monotonic()
    later = {}
    for delay, name, env in (
        (0.1, "host_0.1s", None),
        (1.0, "graph_1s", elsewhere),
        (5.0, "host_5s", None),
    ):
        time.sleep(max(started + delay - time.monotonic(), 0.0))
        later[name] = launch(name, env)

    for name, process in later.items():
        assert process.wait(120) == 2, (name, process.log_text())
    assert wait_until(lambda: not first.is_running(), timeout=180), first.log_text()
    output = first.log_text()
    run_id = re.search(r"\[launch\] run ([0-9a-f]{16})", output).group(1)
    assert first.returncode == 0, output
    assert "run VALID: no fail-safe event" in output, output
    assert re.search(
        r"run finished: 1001 steps .* foreign 0, unauthenticated 0, duplicate 0", output
    ), output

    domain = node_launcher.env["ROS_DOMAIN_ID"]
    holder = f"another tirebench run holds /tirebench on ROS_DOMAIN_ID={domain}"
    for name, process in later.items():
        text = process.log_text()
        (refusal,) = [line for line in text.splitlines() if "error:" in line]
        assert f"{holder}: run {run_id} (" in refusal, (name, text)
        own = re.search(r"\[launch\] run ([0-9a-f]{16})", text).group(1)
        assert (
            f"bench reset for run {own}" not in text and "maneuver 'constant' started" not in text
        ), (name, text)
        if name.startswith("host"):
            assert "started plant" not in text, (name, text)
        print(f"{name}: {refusal}")
