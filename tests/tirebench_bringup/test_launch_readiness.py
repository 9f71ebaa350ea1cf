"""The launcher starts a run only after its nodes' readers have matched their publishers.

The nodes here are real processes that print the readiness lines the bench nodes
log (:mod:`tirebench_node.matched_publishers`) into real log files, late or not at
all; no ROS graph is needed to check the launcher's side of the wait.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

from tirebench_bringup.launch_config import CONTROLLER, PLANT, RECORDER, LaunchConfig
from tirebench_bringup.launch_errors import LaunchError
from tirebench_bringup.node_process import NodeProcess
from tirebench_bringup.node_supervisor import NodeSupervisor
from tirebench_node.matched_publishers import matched_count, matched_line

STATE = "/tirebench/plant_state"
REFERENCE = "/tirebench/reference"
COMMAND = "/tirebench/motor_command"
CONTROLLER_STATE = "/tirebench/controller_state"
ONE_EACH = {STATE: 1, REFERENCE: 1, COMMAND: 1, CONTROLLER_STATE: 1}


def _rosout(node: str, line: str) -> str:
    return f"[INFO] [1798158837.000664931] [tirebench.{node}]: {line}"


def test_matched_count_is_the_newest_line_of_that_topic_only():
    text = "\n".join(
        [
            _rosout("controller", "controller ready: backstepping"),
            _rosout("controller", matched_line(STATE, 1)),
            _rosout("controller", matched_line("/other" + STATE, 3)),  # another namespace
            _rosout("controller", matched_line(STATE, 0)),
            _rosout("controller", matched_line(REFERENCE, 2)),
        ]
    )
    assert matched_count(text, STATE) == 0  # the publisher went away again
    assert matched_count(text, REFERENCE) == 2
    assert matched_count(text, "/other" + STATE) == 3
    assert matched_count(text, COMMAND) is None


def _node(tmp_path: Path, name: str, lines: list[tuple[float, str]]) -> NodeProcess:
    """A process that prints each (delay, line) after its delay, then lives on.

    The script is a file: on the command line, which the log's first line shows, its
    lines would be in the log before the process printed them."""
    script = tmp_path / f"{name}.py"
    script.write_text(
        "import time\n"
        + "".join(
            f"time.sleep({delay!r}); print({_rosout(name, line)!r}, flush=True)\n"
            for delay, line in lines
        )
        + "time.sleep(60)\n"
    )
    return NodeProcess.start(name, [sys.executable, str(script)], tmp_path / f"{name}.log")


@pytest.fixture
def supervisor(tmp_path):
    nodes = NodeSupervisor(LaunchConfig(run_dir=tmp_path), 1, tmp_path, lambda _line: None)
    yield nodes
    for process in nodes.processes.values():
        process.stop(timeout=2.0)


def _add(nodes: NodeSupervisor, spec, process: NodeProcess) -> None:
    nodes.specs[spec.name] = spec
    nodes.processes[spec.name] = process


def test_the_wait_ends_when_the_last_reader_has_matched(supervisor, tmp_path):
    _add(supervisor, PLANT, _node(tmp_path, "plant", [(0.0, matched_line(COMMAND, 1))]))
    _add(
        supervisor,
        CONTROLLER,
        _node(
            tmp_path,
            "controller",
            [(0.0, matched_line(REFERENCE, 1)), (1.5, matched_line(STATE, 1))],  # late
        ),
    )
    supervisor.wait_for_inputs(ONE_EACH, 30.0, time.sleep)
    # Not before the controller's state reader matched (printed 1.5 s after the others).
    assert matched_count(supervisor.processes["controller"].log_text(), STATE) == 1


def test_a_reader_short_of_the_graphs_publishers_is_named_after_the_timeout(supervisor, tmp_path):
    recorder_lines = [(0.0, matched_line(t, 1)) for t in (STATE, REFERENCE, COMMAND)]
    _add(supervisor, RECORDER, _node(tmp_path, "recorder", recorder_lines))  # no controller_state
    _add(supervisor, PLANT, _node(tmp_path, "plant", [(0.0, matched_line(COMMAND, 1))]))
    with pytest.raises(LaunchError) as raised:
        supervisor.wait_for_inputs({**ONE_EACH, COMMAND: 2}, 1.0, time.sleep)
    message = str(raised.value)
    assert message.startswith("inputs not matched after 1 s: ")
    assert f"recorder matched 0 of 1 publisher(s) of {CONTROLLER_STATE}" in message
    assert f"plant matched 1 of 2 publisher(s) of {COMMAND}" in message
    assert f"recorder matched 1 of 2 publisher(s) of {COMMAND}" in message
    assert STATE not in message


def test_a_node_that_exits_while_waited_for_ends_the_wait_naming_it(supervisor, tmp_path):
    process = NodeProcess.start(
        "controller",
        [sys.executable, "-c", "import sys, time; time.sleep(0.3); sys.exit(3)"],
        tmp_path / "controller.log",
    )
    _add(supervisor, CONTROLLER, process)
    # The exit ends the wait, not the 30 s timeout (whose message names what is unmatched).
    with pytest.raises(LaunchError, match="node 'controller' exited with status 3"):
        supervisor.wait_for_inputs(ONE_EACH, 30.0, time.sleep)


def test_nodes_not_started_by_the_launcher_are_not_waited_for(supervisor):
    def no_wait(_seconds: float) -> None:
        pytest.fail("waited although no node was started here")

    supervisor.wait_for_inputs(ONE_EACH, 5.0, no_wait)  # --attach: nothing started here
