"""The ``-p name:=value`` parameters the launcher itself gives each node (before ``--set``).

Each node gets its part of the launch's options (mode, maneuver, controller,
control period, the recorder's output and notes, the live view's address) and
its real-time options (``rt_*``, :mod:`tirebench_node.realtime`).
"""

from __future__ import annotations

from pathlib import Path

from tirebench_bringup.launch_config import (
    CONTROLLER,
    LIVE_VIEW,
    PLANT,
    RECORDER,
    TRAJECTORY,
    LaunchConfig,
)

REALTIME_ROLES = ("plant", "trajectory", "controller")  # the control path: policy, mlock, gc
# Under fifo/rr the recorder and the launcher run one priority below the control path: still
# above every normal task, or the machine's other load starves them (measured: the launcher's
# heartbeat went missing for 0.75 s and the nodes stopped on their lifeline).
SUPPORT_ROLES = ("recorder", "launcher")


def yaml_string(text: str) -> str:
    """``text`` as a YAML single-quoted scalar: rcl parses ``-p name:=value`` values as YAML,
    so free text (empty, or with a colon) must be quoted to stay a string."""
    return "'" + text.replace("'", "''") + "'"


def support_priority(c: LaunchConfig) -> int:
    return max(c.rt_priority - 1, 1)


def realtime_assignments(c: LaunchConfig, node: str) -> list[str]:
    """The real-time parameters (``rt_*``, :mod:`tirebench_node.realtime`) of ``node``."""
    role = "plant" if node == "driver" else node
    own: list[str] = []
    if role in SUPPORT_ROLES and c.rt_policy in ("fifo", "rr"):
        own += [f"rt_policy:={c.rt_policy}", f"rt_priority:={support_priority(c)}"]
    if role in REALTIME_ROLES:
        if c.rt_policy:
            own += [f"rt_policy:={c.rt_policy}", f"rt_priority:={c.rt_priority}"]
        if c.mlock:
            own.append("rt_mlock:=true")
        if c.gc_mode != "default":
            own.append(f"rt_gc:={c.gc_mode}")
    if c.cpu_layout.get(role):
        own.append(f"rt_cpus:={yaml_string('+'.join(map(str, c.cpu_layout[role])))}")
    return own


def launcher_assignments(c: LaunchConfig, node: str, params_file: Path) -> list[str]:
    """The ``name:=value`` parameters the launcher itself gives ``node`` (before ``--set``)."""
    return _own_assignments(c, node, params_file) + realtime_assignments(c, node)


def _own_assignments(c: LaunchConfig, node: str, params_file: Path) -> list[str]:
    period = f"control_period:={c.control_period!r}"
    if node == "driver":
        return [f"device:={yaml_string(c.device)}"] if c.device else []
    return {
        PLANT.name: [f"mode:={c.mode}", period],
        TRAJECTORY.name: [f"mode:={c.mode}", f"maneuver:={c.maneuver}", period]
        + ([f"maneuver_set:={yaml_string(c.maneuver_set)}"] if c.maneuver_set else []),
        CONTROLLER.name: [f"mode:={c.mode}", f"controller:={c.controller}", period],
        RECORDER.name: [
            f"output:={c.record}",
            f"maneuver:={c.maneuver}",
            f"controller:={c.controller}",
            f"parameter_file:={params_file}",
            f"notes:={yaml_string(c.notes)}",
        ],
        LIVE_VIEW.name: (
            [
                f"host:={yaml_string(c.live[0])}",
                f"port:={c.live[1]}",
                f"rate:={float(c.live_rate)!r}",
            ]
            if c.live
            else []
        ),
    }[node]
