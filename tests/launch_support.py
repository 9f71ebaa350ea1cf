"""Run `tirebench launch` as a process while this test process collects the bench's messages."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tirebench_bringup.node_process import NodeProcess, find_executable


@dataclass
class CollectedRun:
    """Messages of one run, by step, and the launcher's exit and output."""

    plant_states: dict[int, object] = field(default_factory=dict)
    controller_states: dict[int, object] = field(default_factory=dict)
    references: dict[int, object] = field(default_factory=dict)
    commands: dict[int, object] = field(default_factory=dict)
    parameter_changes: list = field(default_factory=list)  # rcl_interfaces/ParameterEvent, in order
    exit_code: int | None = None
    output: str = ""


def launch_and_collect(
    graph,
    node_launcher,
    run_dir: Path,
    *launch_args: str,
    timeout: float = 600.0,
    name: str = "launch",
    during=None,
) -> CollectedRun:
    """Start ``tirebench launch ARGS --run-dir RUN_DIR`` and keep every tirebench message.

    The subscriptions are reliable and KEEP_ALL like the bench's own, taken by
    hand (no executor overhead, so this process keeps up), and the launcher
    waits for them before it starts the run (``--extra-subscribers 1``).
    ``during(run)``, if given, is called after each batch of messages (e.g. to
    change a parameter mid-run); the graph's executor is spun meanwhile.
    """
    from rcl_interfaces.msg import ParameterEvent

    from tirebench_msgs.msg import ControllerState, MotorCommand, PlantState, Reference
    from tirebench_node import topics
    from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

    run = CollectedRun()
    ns = "/" + topics.NAMESPACE + "/"
    hand_taken = ManualTakeGroup()
    targets = {}
    for message_type, topic, into in (
        (PlantState, topics.PLANT_STATE, run.plant_states),
        (ControllerState, topics.CONTROLLER_STATE, run.controller_states),
        (Reference, topics.REFERENCE, run.references),
        (MotorCommand, topics.MOTOR_COMMAND, run.commands),
    ):
        subscription = graph.node.create_subscription(
            message_type, ns + topic, lambda _m: None, topics.BENCH_QOS, callback_group=hand_taken
        )
        targets[subscription] = into
    changes = graph.node.create_subscription(
        ParameterEvent,
        ns + topics.PARAMETER_CHANGES,
        lambda _m: None,
        topics.BENCH_QOS,
        callback_group=hand_taken,
    )
    waiter = MessageWaiter(graph.node, [*targets, changes], graph.executor)

    def drain() -> int:
        taken = 0
        for subscription, into in targets.items():
            while (message := waiter.take(subscription)) is not None:
                into[message.step] = message
                taken += 1
        while (event := waiter.take(changes)) is not None:
            run.parameter_changes.append(event)
            taken += 1
        if during is not None:
            during(run)
        return taken

    tirebench = find_executable("tirebench_bringup", "tirebench")
    process: NodeProcess = node_launcher.run_command(
        name,
        [
            str(tirebench),
            "launch",
            *launch_args,
            "--run-dir",
            str(run_dir),
            "--extra-subscribers",
            "1",
        ],
    )
    deadline = time.monotonic() + timeout
    try:
        while process.is_running() and time.monotonic() < deadline:
            drain()
            waiter.wait(0.05)
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < 1.0:  # what was still in flight
            if drain():
                quiet_since = time.monotonic()
            waiter.wait(0.05)
    finally:
        for subscription in [*targets, changes]:
            graph.node.destroy_subscription(subscription)
        waiter.destroy()
    run.exit_code = process.wait(timeout=1.0)
    run.output = process.log_text()
    if run.exit_code is None:
        process.stop()
        run.exit_code = process.returncode
    print(run.output[-3000:], file=sys.stderr)
    return run


def descendants(pid: int) -> set[int]:
    """``pid`` and every process below it (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        current = todo.pop()
        found.add(current)
        todo += children.get(current, [])
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited; only its parent's wait is missing
