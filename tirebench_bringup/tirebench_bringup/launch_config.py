"""What one launch is: its options (:class:`LaunchConfig`), the nodes it starts (:class:`NodeSpec`).

The CLI (:mod:`tirebench_bringup.launcher`) fills a :class:`LaunchConfig` from
the command line; the demo and the tests fill one directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tirebench_bringup.hosts import Placement
from tirebench_bringup.verdict import DEFAULT_MAX_SHARE
from tirebench_control.controller_registry import controller_kinds
from tirebench_node import topic_names

CONTROLLERS = controller_kinds()  # tirebench_control.controller_registry
MODES = ("lockstep", "realtime")
PLANTS = ("simulated", "driver")


@dataclass
class LaunchConfig:
    """Everything one launch needs; the CLI fills it, tests may too."""

    maneuver: str = "ramp"
    maneuver_set: str | None = None  # a set name or YAML file; default: the parameter set's
    parameter_set: str = "bench"
    controller: str = "backstepping"
    mode: str = "lockstep"
    control_period: float = 1e-3
    run_dir: Path | None = None
    record: Path | None = None
    notes: str = ""
    cold_start: bool = False
    timeout: float = 600.0
    graph_timeout: float = 30.0
    use_ros2_cli: bool | None = None
    attach: bool = False  # the nodes run already (started by hand): only reset, start, follow
    extra_subscribers: int = 0  # also wait for this many more subscribers on each bench topic
    discovery_settle: float = 2.0  # [s] after the graph is up, before the reset
    domain_check: float = 1.5  # [s] listening for another run on the domain before starting
    discovery_range: str = "localhost"  # "subnet" only for a bench spread over its own hosts
    plant: str = "simulated"  # or "driver": the hardware driver node instead of the simulator
    device: str | None = None  # the driver's serial device (default: the driver's own)
    node_parameters: dict[str, list[str]] = field(default_factory=dict)  # node -> ["k:=v", ...]
    live: tuple[str, int] | None = None  # (host, port) of the live view; None = no live view
    live_rate: float = 0.0  # [Hz] decimation of the live view; 0 = full rate
    live_wait: float = 0.0  # [s] wait this long for a viewer before the run starts
    max_share: float = DEFAULT_MAX_SHARE  # late/clipped commands above this share of steps: invalid
    allow_retune: bool = (
        False  # parameter changes mid-run keep the run valid (listed): --allow-retune
    )
    # Real-time options (tirebench_node.realtime): policy and priority, memory lock and gc
    # mode for plant, trajectory and controller; cores per role ("launcher" = this process).
    rt_policy: str = ""  # '' = as started | other | fifo | rr
    rt_priority: int = 0
    cpu_layout: dict[str, tuple[int, ...]] = field(default_factory=dict)
    mlock: bool = False
    gc_mode: str = "default"
    placement: Placement = field(default_factory=Placement)  # nodes on other hosts (hosts.py)
    static_peers: str = ""  # ROS_STATIC_PEERS with discovery_range "subnet"


@dataclass(frozen=True)
class NodeSpec:
    """One node the launcher can start: its name in the graph and its ``ros2 run`` executable.

    ``inputs`` are the bench topics (names under the namespace) whose publishers the node's
    readers must have matched before a run starts: the node logs each count
    (:mod:`tirebench_node.matched_publishers`) and the launcher waits for those lines.
    """

    name: str
    package: str
    executable: str
    inputs: tuple[str, ...] = ()


BENCH_TOPICS = (
    topic_names.PLANT_STATE,
    topic_names.REFERENCE,
    topic_names.MOTOR_COMMAND,
    topic_names.CONTROLLER_STATE,
)
PLANT = NodeSpec("plant", "tirebench_plant", "plant_node", (topic_names.MOTOR_COMMAND,))
DRIVER = NodeSpec(  # takes the plant's place
    "plant", "tirebench_plant", "driver_node", (topic_names.MOTOR_COMMAND,)
)
TRAJECTORY = NodeSpec("trajectory", "tirebench_trajectory", "trajectory_node")
CONTROLLER = NodeSpec(
    "controller",
    "tirebench_control",
    "controller_node",
    (topic_names.PLANT_STATE, topic_names.REFERENCE),
)
RECORDER = NodeSpec("recorder", "tirebench_bringup", "recorder_node", BENCH_TOPICS)
RECORDER_WRITE_FAILED = 5  # recorder_node.EXIT_WRITE_FAILED: disk full or I/O error
LIVE_VIEW = NodeSpec("live_view", "tirebench_bringup", "live_view_node")
