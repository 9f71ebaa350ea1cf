"""``tirebench launch``: run one maneuver on the bench with every node its own process.

    tirebench launch --maneuver ramp --params bench --controller backstepping \\
        [--mode lockstep|realtime] [--record DIR] [--notes "tire A, dry"] [--run-dir DIR] \\
        [--live [HOST:]PORT [--live-rate HZ] [--live-wait S]] \\
        [--discovery-range subnet [--static-peers 'A;B'] \\
         --host NODE=HOST --host-prefix HOST=COMMAND]

What it does, in order:

1. Joins an isolated, loopback-only ROS graph: the ROS_DOMAIN_ID of the
   environment if set (so other shells can watch), else one it claims for
   itself (printed).  Picks the run's id (random, 64 bits, printed as
   ``run <16 hex digits>``), starts its heartbeat on ``/tirebench/lifeline``
   and listens ``domain_check`` seconds (1.5; up to 3 s more while the graph
   lists tirebench nodes it has not heard yet) for another run on the domain:
   another launcher's heartbeat or tirebench nodes reporting on
   ``/diagnostics`` (:mod:`tirebench_bringup.run_guard`).  If there is one it
   refuses (exit 2) naming that run and its nodes.  With ``--attach``, nodes
   started by hand (no lifeline) are what it runs on; nodes of another
   launcher still make it refuse.
2. Starts the plant, trajectory and controller nodes (and the recorder with
   ``--record``, the live view with ``--live``), each as its own process group, with
   ``ros2 run <pkg> <exe> --ros-args --params-file <set> -p ...`` when the
   ros2 CLI is on PATH, otherwise the same installed executables directly.
   Each node's output goes to ``<run-dir>/logs/<node>.log``.  Each gets
   ``-p lifeline:=<run id>``: it stops by itself within 2 s once the
   launcher's heartbeat is gone, however the launcher ended (SIGKILL too).
   With ``--host NODE=HOST --host-prefix HOST=COMMAND`` a node runs on
   another host through that command (``ssh HOST``, ``ip netns exec NS``;
   :mod:`tirebench_bringup.hosts`): still this launcher's process, log and
   lifeline; a node there that stops for want of the lifeline mid-run ends
   the run as ``network_link_lost`` naming the host.
3. Waits until the graph is up: every tirebench topic has its publishers and
   subscribers, and the reset and start services answer.
   With ``--live``, says where the live view serves (``ws://HOST:PORT``, for
   the Foxglove app) and, with ``--live-wait S``, waits up to S seconds for a
   viewer to subscribe before the run starts (a lockstep run is over in seconds).
4. Computes the run's initial state from the trajectory library (docs/model.md §4
   start: steady rolling on the reference, or cold), sets it through the
   plant's ``reset`` service after resetting the controller and calling the
   trajectory's ``start``; both requests carry the run id.
5. Shows progress; the run ends when the plant has answered the reference
   sample that carries ``done``.
6. Stops every process (SIGINT to each process group, then SIGTERM, SIGKILL)
   — also on Ctrl-C, when a node dies, or on ``--timeout`` — and exits
   non-zero naming the culprit.

7. Judges the run (:mod:`tirebench_bringup.verdict`): every fail-safe event
   with its cause and first step — from each PlantState and ControllerState
   of this run (its ``run_id``), the plant's or driver's diagnostics, the
   processes and the recorder's counts — hands the verdict to the recorder
   (topic ``run_verdict``) and prints it.  A dead or silent node, or a lost
   device, ends the run within 2 s with that cause.

Exit status: 0 finished and valid; 1 a node failed before the run started
(named); 2 bad arguments, an infeasible maneuver, or another run on the
domain; 3 timed out; 4 the run is invalid (its verdict names the causes: a
trip, a timed-out step, a second command source, ...); 129 SIGHUP; 130
interrupted (SIGINT); 143 SIGTERM.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any, TextIO

from tirebench_bringup.hosts import Placement, PlacementError, lost_link_detail, parse_placement
from tirebench_bringup.node_process import NodeProcess, node_command
from tirebench_bringup.ros_environment import (
    DomainClaim,
    check_loopback_only,
    claim_domain_id,
    ros_environment,
)
from tirebench_bringup.run_guard import Heartbeat, RunScout, new_run_id, run_hex
from tirebench_bringup.verdict import DEFAULT_MAX_SHARE, RunEvent, Verdict, judge, rejudge
from tirebench_control.controller_registry import controller_kinds
from tirebench_model.cli_flags import (
    DEPRECATED_MANEUVER_SET,
    add_maneuver_set_option,
    add_params_option,
)

if TYPE_CHECKING:
    from tirebench_bringup.graph import GraphObserver
    from tirebench_bringup.run_monitor import RunMonitor
    from tirebench_model.parameters import BenchParameters

CONTROLLERS = controller_kinds()  # tirebench_control.controller_registry
MODES = ("lockstep", "realtime")

EXIT_OK, EXIT_NODE_FAILED, EXIT_USAGE, EXIT_TIMEOUT, EXIT_INVALID = 0, 1, 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # 128 + the signal, as for SIGHUP (129)


class LaunchError(RuntimeError):
    def __init__(self, message: str, exit_code: int, node: str | None = None) -> None:
        super().__init__(message)
        self.exit_code = exit_code
        self.node = node  # the node that failed, if one did


class RunAborted(LaunchError):
    """The run was cut short by a fail-safe event (a node died, the device was lost): invalid."""

    def __init__(self, message: str, event: RunEvent, node: str | None = None) -> None:
        super().__init__(message, EXIT_INVALID, node)
        self.event = event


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
    name: str
    package: str
    executable: str


PLANT = NodeSpec("plant", "tirebench_plant", "plant_node")
DRIVER = NodeSpec("plant", "tirebench_plant", "driver_node")  # takes the plant's place
PLANTS = ("simulated", "driver")
TRAJECTORY = NodeSpec("trajectory", "tirebench_trajectory", "trajectory_node")
CONTROLLER = NodeSpec("controller", "tirebench_control", "controller_node")
RECORDER = NodeSpec("recorder", "tirebench_bringup", "recorder_node")
RECORDER_WRITE_FAILED = 5  # recorder_node.EXIT_WRITE_FAILED: disk full or I/O error
LIVE_VIEW = NodeSpec("live_view", "tirebench_bringup", "live_view_node")


def yaml_string(text: str) -> str:
    """``text`` as a YAML single-quoted scalar: rcl parses ``-p name:=value`` values as YAML,
    so free text (empty, or with a colon) must be quoted to stay a string."""
    return "'" + text.replace("'", "''") + "'"


def parameter_file(parameter_set: str) -> Path:
    """The YAML file of a shipped set name, or the given path."""
    from tirebench_model.parameters import ParameterError, parameter_set_file

    try:
        return parameter_set_file(parameter_set)
    except ParameterError as error:
        raise LaunchError(f"--params {parameter_set!r}: {error.one_line()}", EXIT_USAGE) from None


def checked_parameter_set(parameter_set: str) -> BenchParameters:
    """The parameter set, read and validated as the nodes will read it, before any node starts.

    One reader (:mod:`tirebench_params.parameter_file`, rcl's value rules): a
    file the nodes would refuse, or read differently, stops the launch with exit
    status 2 and one line naming the file and the key.
    """
    from tirebench_model.parameters import ParameterError, load_parameter_set

    path = parameter_file(parameter_set)
    try:
        return load_parameter_set(path)
    except ParameterError as error:
        raise LaunchError(f"--params {parameter_set!r}: {error.one_line()}", EXIT_USAGE) from None


REALTIME_ROLES = ("plant", "trajectory", "controller")  # the control path: policy, mlock, gc
# Under fifo/rr the recorder and the launcher run one priority below the control path: still
# above every normal task, or the machine's other load starves them (measured: the launcher's
# heartbeat went missing for 0.75 s and the nodes stopped on their lifeline).
SUPPORT_ROLES = ("recorder", "launcher")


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


def effective_parameters(config: LaunchConfig, node: str) -> dict[str, Any]:
    """The parameters ``node`` runs with, flat (``friction.preset``), as the launcher starts it: the
    parameter set's file, then the launcher's own ``-p`` values, then ``--set`` — in that order, as
    rcl applies them (``-p`` values are YAML).  The one place that knows this: the start state,
    the bag's configuration and the report use it.

    Raises:
        LaunchError: the parameter file cannot be read.
    """
    from tirebench_params.parameter_file import (
        ParameterFileError,
        bench_block,
        parse_assignment,
        read_parameter_file,
    )

    params_file = parameter_file(config.parameter_set)
    try:  # the one reader, rcl's value rules (tirebench_params.parameter_file)
        values = bench_block(read_parameter_file(params_file))
    except ParameterFileError as error:
        raise LaunchError(f"--params {config.parameter_set!r}: {error}", EXIT_USAGE) from None
    spec_name = "driver" if node == PLANT.name and config.plant == "driver" else node
    assignments = launcher_assignments(config, spec_name, params_file) + config.node_parameters.get(
        node, []
    )
    for assignment in assignments:
        try:
            name, value = parse_assignment(assignment, source=f"parameters of {node}")
        except ParameterFileError as error:
            raise LaunchError(str(error), EXIT_USAGE) from None
        if name in ("friction.preset", "friction.model"):
            # Another friction model: the set's own friction values no longer apply (as the nodes
            # do).
            values = {k: v for k, v in values.items() if not k.startswith("friction.")}
        values[name] = value
    return values


def bench_parameters_of_node(values: dict[str, Any]) -> Any:
    """BenchParameters from a node's effective parameters (its own, non-bench keys left out)."""
    import dataclasses

    from tirebench_model.parameters import BenchParameters, ParameterError, parameters_from_mapping

    bench_keys = {f.name for f in dataclasses.fields(BenchParameters)} - {"friction"}
    mapping = {k: v for k, v in values.items() if k in bench_keys or k.startswith("friction.")}
    try:
        return parameters_from_mapping(mapping, source="effective parameters")
    except ParameterError as error:
        raise LaunchError(f"effective parameters: {error}", EXIT_USAGE) from None


def effective_configuration(config: LaunchConfig) -> dict[str, Any]:
    """What runs, for the bag: mode, period, plant kind and device, every node's effective
    parameters,
    the maneuver's definition (its YAML entry and the content of any CSV it reads)."""
    import yaml

    from tirebench_trajectory.maneuver_presets import maneuver_set_path

    plant_kind = {"kind": config.plant}
    if config.plant == "driver":
        plant_kind["device"] = config.device or "(the driver's default)"
    nodes = {
        name: effective_parameters(config, name)
        for name in (PLANT.name, TRAJECTORY.name, CONTROLLER.name)
    }
    maneuver: dict[str, Any] = {"name": config.maneuver}
    set_name = (
        nodes[TRAJECTORY.name].get("maneuver_set")
        or config.maneuver_set
        or nodes[TRAJECTORY.name].get("name", "bench")
    )
    try:
        path = maneuver_set_path(str(set_name))
        document = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        entry = (document.get("maneuvers") or {}).get(config.maneuver)
        maneuver.update(set=str(path), definition=entry)
        files = {}
        for section in (entry or {}).values():
            if isinstance(section, dict) and section.get("type") == "csv" and "file" in section:
                csv_path = path.parent / str(section["file"])
                files[str(section["file"])] = csv_path.read_text(encoding="utf-8")
        if files:
            maneuver["csv"] = files
    except Exception as error:  # noqa: BLE001 (the node refuses a bad maneuver; here: say what we could not read)
        maneuver["error"] = f"maneuver definition not read: {error}"
    return {
        "mode": config.mode,
        "control_period": config.control_period,
        "plant": plant_kind,
        "parameter_set": config.parameter_set,
        "nodes": nodes,
        "maneuver": maneuver,
    }


class Launch:
    """One running launch: processes, graph observer, the run protocol."""

    POLL_PERIOD = 0.05  # s between looks at the processes and the plant's newest state

    def __init__(self, config: LaunchConfig, out: TextIO = sys.stdout) -> None:
        self.config = config
        self.out = out
        self.claim: DomainClaim | None = None
        self.processes: dict[str, NodeProcess] = {}
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        self.run_dir = (config.run_dir or Path("runs") / f"{stamp}-{config.maneuver}").resolve()
        self.env: dict[str, str] = {}
        self.observer: GraphObserver | None = None
        self.monitor: RunMonitor | None = None  # once the graph is up
        self.last_step: int | None = None
        self.final_state: Any = None  # the newest PlantState (a generated message: untyped)
        self.run_id = new_run_id()
        self.heartbeat: Heartbeat | None = None
        self.scout: RunScout | None = None

    def _graph(self) -> GraphObserver:
        """The graph observer (made by :meth:`claim_domain`, which every later phase follows)."""
        if self.observer is None:
            raise RuntimeError("the launcher has no graph observer: claim_domain() first")
        return self.observer

    def _run_monitor(self) -> RunMonitor:
        """The run monitor (made by :meth:`wait_for_graph`, which every later phase follows)."""
        if self.monitor is None:
            raise RuntimeError("the launcher has no run monitor: wait_for_graph() first")
        return self.monitor

    def say(self, message: str) -> None:
        print(f"[launch] {message}", file=self.out, flush=True)

    # -- set-up ------------------------------------------------------------
    def prepare_environment(self) -> None:
        if self.config.attach and not os.environ.get("ROS_DOMAIN_ID"):
            raise LaunchError(
                "--attach needs the nodes' ROS_DOMAIN_ID in the environment "
                "(source tools/env.sh in every shell)",
                EXIT_USAGE,
            )
        if os.environ.get("ROS_DOMAIN_ID"):
            domain_id = int(os.environ["ROS_DOMAIN_ID"])
        else:
            self.claim = claim_domain_id()
            domain_id = self.claim.domain_id
        try:
            self.env = ros_environment(
                domain_id,
                discovery_range=self.config.discovery_range,
                static_peers=self.config.static_peers,
            )
        except ValueError as error:
            raise LaunchError(f"--static-peers: {error}", EXIT_USAGE) from None
        if self.config.discovery_range == "localhost":
            check_loopback_only(self.env)
        # This process observes the graph, so it joins it too.
        for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS"):
            if key in self.env:
                os.environ[key] = self.env[key]
            else:
                os.environ.pop(key, None)
        where = "loopback only" if self.config.discovery_range == "localhost" else "the subnet"
        self.say(f"ROS_DOMAIN_ID={domain_id}, discovery on {where}; run directory {self.run_dir}")
        self.say(f"run {run_hex(self.run_id)}")

    def claim_domain(self) -> None:
        """Start the heartbeat; refuse (exit 2) if another run is heard on the domain."""
        from tirebench_bringup.graph import GraphObserver

        self.observer = GraphObserver(f"tirebench_launcher_{run_hex(self.run_id)}")
        self.heartbeat = Heartbeat(self.observer.node, self.run_id)
        self.scout = RunScout(self.observer.node, self.run_id)
        self.refuse_other_runs(self.config.domain_check, graph_grace=3.0)

    def refuse_other_runs(self, listen: float, graph_grace: float = 0.0) -> None:
        if self.scout is None:
            raise RuntimeError("the launcher has no run scout: claim_domain() first")
        found = self.scout.listen(
            self._graph().spin,
            listen,
            allow_hand_started=self.config.attach,
            graph_grace=graph_grace,
        )
        if found:
            advice = (
                "stop it, or use another ROS_DOMAIN_ID"
                if self.config.attach
                else "stop it, use another ROS_DOMAIN_ID, or --attach to run on nodes started by "
                "hand"
            )
            raise LaunchError(
                f"another tirebench run is on ROS_DOMAIN_ID="
                f"{os.environ.get('ROS_DOMAIN_ID')}: {found.describe()}; {advice}",
                EXIT_USAGE,
            )

    def node_arguments(self, spec: NodeSpec, params_file: Path) -> list[str]:
        # The live view serves topics: it takes no bench parameter set.
        args = [] if spec is LIVE_VIEW else ["--params-file", str(params_file)]
        spec_name = "driver" if spec is DRIVER else spec.name
        own = launcher_assignments(self.config, spec_name, params_file)
        if spec is RECORDER:
            own.append(f"run_id:={yaml_string(run_hex(self.run_id))}")
        own.append(f"lifeline:={yaml_string(run_hex(self.run_id))}")
        for assignment in own + self.config.node_parameters.get(spec.name, []):
            args += ["-p", assignment]
        return args

    def start_nodes(self) -> None:
        params_file = parameter_file(self.config.parameter_set)
        live = [LIVE_VIEW] if self.config.live else []
        if self.config.attach:
            self.say("attaching to nodes already running on this graph")
            specs = live  # a viewer, not a bench node: started for this launch all the same
        else:
            if self.config.record:
                import yaml

                configuration = self.run_dir / "effective_configuration.yaml"
                configuration.parent.mkdir(parents=True, exist_ok=True)
                configuration.write_text(
                    yaml.safe_dump(effective_configuration(self.config), sort_keys=False)
                )
                self.config.node_parameters.setdefault(RECORDER.name, []).insert(
                    0, f"configuration_file:={yaml_string(str(configuration))}"
                )
            plant = DRIVER if self.config.plant == "driver" else PLANT
            specs = (
                [plant, TRAJECTORY, CONTROLLER] + ([RECORDER] if self.config.record else []) + live
            )
        # The recorder first: it must be subscribed before anything is published.
        for spec in sorted(specs, key=lambda s: s is not RECORDER):
            command = node_command(
                spec.package,
                spec.executable,
                self.node_arguments(spec, params_file),
                env=self.env,
                use_ros2_cli=self.config.use_ros2_cli,
            )
            # On another host: through that host's prefix (ip netns exec, ssh), still this
            # launcher's process, log and lifeline (tirebench_bringup.hosts).
            host = self.config.placement.host_of(spec.name)
            command = self.config.placement.command_on_host(spec.name, command, self.env)
            self.processes[spec.name] = NodeProcess.start(
                spec.name, command, self.run_dir / "logs" / f"{spec.name}.log", env=self.env
            )
            shown = (
                command[: len(self.config.placement.prefixes[host]) + 1] if host else command[:3]
            )
            self.say(
                f"started {spec.name}{f' on host {host}' if host else ''}: "
                f"{' '.join(shown)} ... (pid {self.processes[spec.name].process.pid})"
            )
        self.apply_own_realtime()

    def apply_own_realtime(self) -> None:
        """``--cpu launcher=...`` and, under fifo/rr, one priority below the control path:
        this process only, after its children started (they would inherit it)."""
        from tirebench_node import realtime

        c = self.config
        policy = c.rt_policy if c.rt_policy in ("fifo", "rr") else ""
        options = realtime.RealtimeOptions(
            policy=policy,
            priority=support_priority(c) if policy else 0,
            cpus=c.cpu_layout.get("launcher", ()),
        )
        if options == realtime.RealtimeOptions():
            return
        applied = realtime.apply(options)
        self.say(
            f"launcher: scheduling {applied.policy} {applied.priority}, CPU "
            f"{'+'.join(map(str, applied.cpus))}"
            + "".join(f"; {problem}" for problem in applied.problems)
        )

    def check_processes(self) -> None:
        for name, process in self.processes.items():
            if not process.is_running():
                if name == RECORDER.name and process.returncode == RECORDER_WRITE_FAILED:
                    # The recorder's own cause (disk full, I/O error) is its last error line.
                    cause = next(
                        (
                            line.split("recorder: ", 1)[1]
                            for line in reversed(process.log_text().splitlines())
                            if "recorder: " in line and ("ENOSPC" in line or "writing" in line)
                        ),
                        "the bag could not be written",
                    )
                    raise LaunchError(
                        f"recorder could not write the bag ({cause}); the run is invalid: its "
                        f"recording stops there; the bag {self.config.record} is recoverable up to "
                        f"that point with: tirebench recover {self.config.record}",
                        EXIT_NODE_FAILED,
                        node=name,
                    )
                tail = "\n".join(process.log_text().splitlines()[-15:])
                raise LaunchError(
                    f"node '{name}' exited with status {process.returncode}; "
                    f"last lines of {process.log_path}:\n{tail}",
                    EXIT_NODE_FAILED,
                    node=name,
                )

    def wait_for_graph(self) -> None:
        from tirebench_node import topics

        ns = "/" + topics.NAMESPACE + "/"
        others = (
            (1 if self.config.record else 0)
            + (1 if self.config.live else 0)
            + self.config.extra_subscribers
        )
        expected = {  # topic -> (publishers, subscribers other than this launcher)
            ns + topics.PLANT_STATE: (1, 1 + others),
            ns + topics.REFERENCE: (1, 1 + others),
            ns + topics.MOTOR_COMMAND: (1, 1 + others),
            ns + topics.CONTROLLER_STATE: (1, others),
        }
        deadline = time.monotonic() + self.config.graph_timeout
        for topic, (publishers, subscribers) in expected.items():
            while not self._graph().wait_for_endpoints(topic, publishers, subscribers, timeout=0.5):
                self.check_processes()
                if time.monotonic() > deadline:
                    raise LaunchError(
                        f"graph not up after {self.config.graph_timeout} s: {topic} has "
                        f"{len(self._graph().publishers(topic))} publishers / "
                        f"{len(self._graph().subscribers(topic))} subscribers, expected "
                        f"{publishers} / {subscribers}",
                        EXIT_NODE_FAILED,
                    )
        # The launcher's own subscriptions (every state, for the verdict) after the counts
        # above, which must not include them; they match during the pause below.
        from tirebench_bringup.run_monitor import RunMonitor

        self.monitor = RunMonitor(self._graph().node)
        # DDS discovery is per participant: that this process sees a subscriber does not
        # mean every publisher has matched it yet, and a VOLATILE sample published
        # before the match is not delivered to it (measured: ~0.3 s of a run lost by a
        # monitoring subscriber without this pause, none with it).
        # Another run that came up while this one started (or was heard only now) is refused
        # before this launch resets anything.
        self.refuse_other_runs(self.config.discovery_settle)
        self.say(
            "graph is up: "
            + ", ".join(f"{t} ({p} pub / {s} sub)" for t, (p, s) in expected.items())
        )

    def announce_live_view(self, timeout: float = 15.0) -> None:
        """Say where the live view serves; with --live-wait, wait for a viewer to subscribe."""
        from tirebench_bringup.live_view_node import SERVING_LINE

        process = self.processes.get(LIVE_VIEW.name)
        if process is None:
            return
        deadline = time.monotonic() + timeout
        while (line := _log_line(process.log_text(), SERVING_LINE)) is None:
            self.check_processes()
            if time.monotonic() > deadline:
                raise LaunchError(
                    f"live view did not start serving within {timeout:g} s "
                    f"(see {process.log_path})",
                    EXIT_NODE_FAILED,
                    node=LIVE_VIEW.name,
                )
            time.sleep(0.05)
        url = line.split(SERVING_LINE, 1)[1].split()[0]
        self.say(
            f"live view: {url} (Foxglove: Open connection -> Foxglove WebSocket -> {url}; "
            f"layout {_layout_path()})"
        )
        wait = self.config.live_wait
        if wait <= 0:
            return
        self.say(f"waiting up to {wait:g} s for a viewer to subscribe")
        deadline = time.monotonic() + wait
        while " subscribed to " not in process.log_text():
            self.check_processes()
            if time.monotonic() > deadline:
                self.say(f"no viewer subscribed within {wait:g} s: starting anyway")
                return
            if self.observer is not None:
                self.observer.spin(0.1)
            else:
                time.sleep(0.1)
        self.say("a viewer subscribed: starting")

    # Any: rclpy's service types, requests and responses are generated classes without types.
    def call(self, service_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        client = self._graph().node.create_client(service_type, name)
        try:
            deadline = time.monotonic() + timeout
            while not client.service_is_ready():
                self.check_processes()
                if time.monotonic() > deadline:
                    raise LaunchError(f"service {name} not available", EXIT_NODE_FAILED)
                self._graph().spin(0.05)
            future = client.call_async(request)
            while not future.done():
                self.check_processes()
                if time.monotonic() > deadline:
                    raise LaunchError(
                        f"service {name} did not answer in {timeout} s", EXIT_NODE_FAILED
                    )
                self._graph().spin(0.02)
            return future.result()
        finally:
            self._graph().node.destroy_client(client)

    # -- the run -------------------------------------------------------------
    def start_run(self) -> None:
        from tirebench_msgs.srv import ResetBench, ResetController, StartManeuver
        from tirebench_node import topics
        from tirebench_trajectory.initial_state import initial_bench_state
        from tirebench_trajectory.maneuver_presets import load_maneuver

        # The start state from the effective parameters: the reference is the trajectory node's
        # (its bench parameters after --set), so steady rolling on it is ω1d(0), i_ad(0) of those.
        trajectory = effective_parameters(self.config, TRAJECTORY.name)
        params = bench_parameters_of_node(trajectory)
        from tirebench_trajectory.maneuver_presets import ManeuverError

        try:
            maneuver = load_maneuver(
                self.config.maneuver,
                params,
                trajectory.get("maneuver_set") or self.config.maneuver_set,
            )
            initial = initial_bench_state(maneuver, params, cold=self.config.cold_start)
        except ManeuverError as error:
            raise LaunchError(f"--maneuver {self.config.maneuver!r}: {error}", EXIT_USAGE) from None

        ns = "/" + topics.NAMESPACE + "/"
        # Order: the controller forgets any earlier run, the trajectory publishes its
        # first samples, and only then does the plant publish step 0 — so the
        # controller already has the reference of every state it is asked about.
        # The run's start tells the controller's friction-state observer where to start
        # (docs/model.md
        # §5.1).
        response = self.call(
            ResetController,
            ns + topics.CONTROLLER_RESET_RUN_SERVICE,
            ResetController.Request(friction_at_steady_state=initial.friction_at_steady_state),
        )
        if not response.success:
            raise LaunchError(f"controller refused the reset: {response.message}", EXIT_NODE_FAILED)
        response = self.call(
            StartManeuver,
            ns + topics.START_SERVICE,
            StartManeuver.Request(maneuver=self.config.maneuver, first_step=0, run_id=self.run_id),
        )
        if not response.success:
            raise LaunchError(f"trajectory refused to start: {response.message}", EXIT_USAGE)
        self.last_step = response.last_step
        self.say(
            f"maneuver {self.config.maneuver!r} started: {response.duration:g} s, "
            f"{response.last_step + 1} steps"
        )
        self._run_monitor().discard()
        response = self.call(
            ResetBench,
            ns + topics.RESET_SERVICE,
            ResetBench.Request(
                tire_speed=initial.tire_speed,
                roller_speed=initial.roller_speed,
                current=initial.current,
                friction_at_steady_state=initial.friction_at_steady_state,
                step=0,
                time=0.0,
                run_id=self.run_id,
            ),
        )
        if not response.success:
            raise LaunchError(f"plant refused the reset: {response.message}", EXIT_NODE_FAILED)
        self.say(response.message)

    def follow_run(self) -> None:
        """Follow the run to its last step; every step's flags go to the verdict (RunMonitor).

        Ends early, within 2 s, when a node dies or stops publishing or the device link is lost
        (:class:`RunAborted`)."""
        monitor = self._run_monitor()
        last_step = self.last_step
        if last_step is None:
            raise RuntimeError("the run has no last step: start_run() first")
        monitor.begin(last_step, self.run_id)  # states of another run are not this run's
        started = time.monotonic()
        last_report = started
        while True:
            self._graph().spin(self.POLL_PERIOD)
            monitor.poll()
            try:
                self.check_processes()
            except LaunchError as error:
                if error.node == LIVE_VIEW.name:
                    # A viewer is no part of the measurement: the run goes on without it.
                    self.say(
                        "warning: the live view stopped, the run goes on: "
                        f"{str(error).splitlines()[0]}"
                    )
                    self.processes.pop(LIVE_VIEW.name)
                    continue
                monitor.poll()
                if (
                    error.node in (CONTROLLER.name, TRAJECTORY.name)
                    and PLANT.name in self.processes
                ):
                    self.observe_fail_safe()  # the plant should go to 0 V by its timeout
                step = monitor.newest.step if monitor.newest is not None else None
                raise RunAborted(
                    str(error), self.node_end_event(error, step), node=error.node
                ) from None
            reason = monitor.stop_reason()
            if reason is not None and reason.cause == "node_died":
                reason = self.silence_on_host(reason)
            if reason is not None:
                raise RunAborted(
                    f"run stopped at step {reason.first_step}: {reason.detail}", reason
                )
            now = time.monotonic()
            state = monitor.newest
            if state is not None and state.step > self.last_step:
                self.final_state = state
                break
            if now - started > self.config.timeout:
                step = state.step if state is not None else "none"
                raise LaunchError(
                    f"run timed out after {self.config.timeout} s at step "
                    f"{step} of {self.last_step}",
                    EXIT_TIMEOUT,
                )
            if now - last_report >= 1.0 and state is not None:
                last_report = now
                elapsed = now - started
                stamp = state.header.stamp.sec + state.header.stamp.nanosec * 1e-9
                self.say(
                    f"t = {stamp:7.3f} s  step {state.step}/{self.last_step}  "
                    f"({state.step / elapsed:,.0f} steps/s)  v = "
                    f"{state.roller_surface_speed:.3f} m/s  s = {state.slip_velocity:+.4f} "
                    f"m/s  i = {state.current:.3f} A  timeouts {state.timed_out_steps}"
                    + self.realtime_health(state.step)
                )
        monitor.wait_for_final_diagnostics(self._graph().spin)
        elapsed = time.monotonic() - started
        # A second source's answer to the last steps can come after them: the newest counters.
        final = self.final_state = monitor.newest
        self.say(
            f"run finished: {last_step + 1} steps in {elapsed:.2f} s "
            f"({(last_step + 1) / elapsed:,.0f} steps/s); timeouts "
            f"{final.timed_out_steps}, clipped {final.clipped_commands}, "
            f"rejected {final.rejected_commands}, foreign {final.foreign_commands}, "
            f"duplicate {final.duplicate_commands}"
        )
        self.report_command_sources(final)

    def realtime_health(self, step: int) -> str:
        """In real time, for the progress line: late share and deadline misses so far (from
        the plant's newest /diagnostics, 1 Hz; n/a before the first)."""
        if self.config.mode != "realtime" or self.monitor is None:
            return ""
        values = self.monitor.plant_values
        if "late_commands" not in values:
            return "  late n/a  misses n/a"
        late = int(values["late_commands"])
        return f"  late {late / max(step, 1):.1%}  misses {values.get('deadline_misses', 'n/a')}"

    def node_end_event(self, error: LaunchError, step: int | None) -> RunEvent:
        """The event of a node that ended mid-run: ``network_link_lost`` naming the host when a
        node on another host stopped because it no longer heard this launcher, else node_died."""
        host = self.config.placement.host_of(error.node) if error.node else None
        if host is not None and error.node in self.processes:
            detail = lost_link_detail(error.node, host, self.processes[error.node].log_text())
            if detail is not None:
                self.say(f"network link lost: {detail}")
                return RunEvent("network_link_lost", step, detail=detail)
        return RunEvent("node_died", step, detail=str(error).splitlines()[0])

    def silence_on_host(self, reason: RunEvent, grace: float = 1.0) -> RunEvent:
        """A silent node on another host: ``network_link_lost`` if it stops within ``grace``
        seconds saying it lost the lifeline (it does within 2 s of losing it), else the silence
        with its host named."""
        for node, host in self.config.placement.node_hosts.items():
            if f"the {node} published no state" in reason.detail:
                process = self.processes.get(node)
                if process is not None and process.wait(grace) is not None:
                    detail = lost_link_detail(node, host, process.log_text())
                    if detail is not None:
                        self.say(f"network link lost: {detail}")
                        return RunEvent("network_link_lost", reason.first_step, detail=detail)
                return RunEvent(
                    reason.cause,
                    reason.first_step,
                    detail=f"{reason.detail} (it runs on host {host!r}: the node or the link "
                    f"to {host!r} is lost)",
                )
        return reason

    # Any: a PlantState (a generated message class without types).
    def report_command_sources(self, final: Any) -> None:
        """Name the command publishers when the plant rejected commands of another run or second
        answers for a step (the verdict's foreign_command / duplicate_command: exit 4)."""
        from tirebench_node import topics

        if not (final.foreign_commands or final.duplicate_commands):
            return
        publishers = sorted(
            {
                f"{p.node_namespace.rstrip('/')}/{p.node_name}"
                for p in self._graph().publishers(f"/{topics.NAMESPACE}/{topics.MOTOR_COMMAND}")
            }
        )
        self.say(
            f"run {run_hex(self.run_id)} is invalid: a second command source — the plant rejected "
            f"{final.duplicate_commands} second answers for a step (a node echoing this run's "
            f"identity: the first answer of each step was applied, whichever node sent it) and "
            f"{final.foreign_commands} commands of another run (none applied). Publishers of "
            f"motor_command: {', '.join(publishers) or 'none seen'}"
        )

    def observe_fail_safe(self, wait: float = 1.0) -> None:
        """After a node died mid-run: report whether the plant went to 0 V (its timeout)."""
        deadline = time.monotonic() + wait
        while time.monotonic() < deadline:
            self._run_monitor().poll()
            state = self._run_monitor().newest
            if state is not None and state.command_timeout and state.applied_voltage == 0.0:
                self.say(
                    f"plant fail-safe: no command within its timeout, 0 V applied from step "
                    f"{state.step} ({state.timed_out_steps} steps timed out so far)"
                )
                return
            self._graph().spin(self.POLL_PERIOD)
        self.say(f"plant did not report a command timeout within {wait} s")

    # -- the verdict ---------------------------------------------------------
    def judge(self, extra: list[RunEvent]) -> Verdict:
        """The launcher's verdict from what it saw (and ``extra`` events: an abort, an incomplete
        run)."""
        events = (self.monitor.events() if self.monitor is not None else []) + extra
        steps = (self.last_step + 1) if self.last_step is not None else 0
        return judge(events, steps, self.config.max_share, source="launcher")

    def hand_verdict_to_recorder(self, verdict: Verdict) -> None:
        if self.monitor is None:
            return
        delivered = self.monitor.publish_verdict(verdict)
        if self.config.record and not delivered:
            self.say(
                "warning: the recorder did not acknowledge the run verdict; "
                "the bag's verdict has the recorder's counts only"
            )

    def bag_verdict(self) -> Verdict | None:
        """The verdict the recorder wrote into the bag when it closed (it adds its own counts)."""
        if not self.config.record:
            return None
        metadata = Path(self.config.record) / "metadata.yaml"
        try:
            import yaml

            document = yaml.safe_load(metadata.read_text())
            custom = document["rosbag2_bagfile_information"].get("custom_data") or {}
            return Verdict.from_custom_data(custom)
        except (OSError, KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError) as error:
            self.say(f"warning: no verdict in {metadata} ({error})")
            return None

    def report_verdict(self, verdict: Verdict) -> None:
        for line in verdict.summary_lines():
            self.say(line)

    # -- tear-down -----------------------------------------------------------
    def stop(self) -> dict[str, int]:
        """Stop every process; the recorder last, so it sees every message."""
        codes = {}
        if self.monitor is not None:
            self.monitor.close()
            self.monitor = None
        for name in [n for n in self.processes if n != RECORDER.name] + [
            n for n in self.processes if n == RECORDER.name
        ]:
            codes[name] = self.processes[name].stop()
        # The heartbeat only now: a node still stopping must not see its lifeline lost.
        if self.heartbeat is not None:
            self.heartbeat.stop()
            self.heartbeat = None
        if self.observer is not None:
            self.observer.close()
            self.observer = None
        if LIVE_VIEW.name in self.processes:
            from tirebench_bringup.live_view_node import SUMMARY_LINE

            summary = _log_line(self.processes[LIVE_VIEW.name].log_text(), SUMMARY_LINE)
            self.say(
                "live view: "
                + (
                    summary.split(SUMMARY_LINE, 1)[1].strip()
                    if summary
                    else "n/a (the live view wrote no summary; see its log)"
                )
            )
        if self.claim is not None:
            self.claim.release()
        return codes


def _layout_path() -> str:
    """The installed Foxglove layout of the live view (README, "Watching a run live")."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return str(
            Path(get_package_share_directory("tirebench_bringup"))
            / "layouts"
            / "tirebench_live.json"
        )
    except (ImportError, LookupError):  # PackageNotFoundError is a KeyError
        return "share/tirebench_bringup/layouts/tirebench_live.json"


def _log_line(text: str, marker: str) -> str | None:
    """The last line of a node's log that contains ``marker``."""
    found = [line for line in text.splitlines() if marker in line]
    return found[-1] if found else None


def run_launch(config: LaunchConfig, out: TextIO = sys.stdout) -> int:
    """Run one launch to the end; the exit status of ``tirebench launch``.

    Once the run has started, whatever ends it, the launcher judges it (:mod:`.verdict`), hands
    the verdict to the recorder, prints it and exits 4 if it is invalid (a timeout, Ctrl-C
    and SIGTERM keep their own statuses 3, 130, 143)."""
    launch = Launch(config, out)
    interrupted: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        interrupted.append(signum)
        raise KeyboardInterrupt

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGHUP)}
    code = EXIT_OK
    extra: list[RunEvent] = []
    run_started = False
    verdict = None
    try:  # whatever happens inside, every node is stopped (finally)
        try:
            if not config.attach:
                checked_parameter_set(config.parameter_set)
            launch.prepare_environment()
            launch.claim_domain()
            launch.start_nodes()
            launch.wait_for_graph()
            launch.announce_live_view()
            launch.start_run()
            run_started = True
            launch.follow_run()
        except RunAborted as error:
            launch.say(f"error: {error}")
            extra.append(error.event)
            code = EXIT_INVALID
        except LaunchError as error:
            launch.say(f"error: {error}")
            code = error.exit_code
            if run_started:
                extra.append(
                    RunEvent(
                        "run_incomplete", _newest_step(launch), detail=str(error).splitlines()[0]
                    )
                )
        except KeyboardInterrupt:
            code = 128 + interrupted[0] if interrupted else EXIT_INTERRUPTED
            name = {EXIT_TERMINATED: "SIGTERM", 128 + signal.SIGHUP: "SIGHUP"}.get(
                code, "interrupted"
            )
            launch.say(
                ("terminated" if interrupted else "interrupted") + f" ({name}): stopping every node"
            )
            if run_started:
                extra.append(RunEvent("run_incomplete", _newest_step(launch), detail=name))
        if run_started:
            try:
                verdict = launch.judge(extra)
                launch.hand_verdict_to_recorder(verdict)
            except Exception as error:  # noqa: BLE001 (the nodes must be stopped whatever happens)
                launch.say(f"error: judging the run failed: {error!r}")
                code = code or EXIT_NODE_FAILED
    finally:
        codes = launch.stop()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if codes:
            launch.say(
                "stopped: "
                + ", ".join(f"{n} ({c})" for n, c in codes.items())
                + f"; logs in {launch.run_dir / 'logs'}"
            )
    if verdict is not None:
        recorded = launch.bag_verdict()
        if recorded is not None and recorded.source.startswith("launcher"):
            verdict = recorded  # the launcher's events and the recorder's counts, judged together
            launch.say(f"verdict written to the bag {config.record}")
        elif recorded is not None:
            # The recorder never got the launcher's verdict (it judged alone): both together here;
            # the bag keeps the recorder's own.
            verdict = rejudge(
                verdict, recorded.events, source="launcher + the bag's recorder-only verdict"
            )
            launch.say(
                f"warning: the bag {config.record} holds the recorder's own verdict only "
                f"({recorded.headline()}); the launcher's events were not recorded in it"
            )
        launch.report_verdict(verdict)
        if code == EXIT_OK and not verdict.valid:
            code = EXIT_INVALID
    return code


def _newest_step(launch: Launch) -> int | None:
    monitor = launch.monitor
    return monitor.newest.step if monitor is not None and monitor.newest is not None else None


def parse_node_parameters(values: Sequence[str]) -> dict[str, list[str]]:
    """``plant.command_timeout:=0.2`` → {"plant": ["command_timeout:=0.2"]}.

    Each value is read here as the node will read it
    (:func:`tirebench_params.parameter_file.parse_assignment`, rcl's rules:
    ``1e9`` is a number, ``'1e9'`` a string); one that cannot be a parameter
    value stops the launch (exit 2) before any node starts.
    """
    from tirebench_params.parameter_file import ParameterFileError, parse_assignment

    result: dict[str, list[str]] = {}
    for value in values:
        node, sep, assignment = value.partition(".")
        if (
            not sep
            or ":=" not in assignment
            or node not in ("plant", "trajectory", "controller", "recorder", "live_view")
        ):
            raise LaunchError(
                f"--set {value!r}: expected NODE.NAME:=VALUE with NODE one of "
                "plant, trajectory, controller, recorder, live_view",
                EXIT_USAGE,
            )
        try:
            parse_assignment(assignment, source=f"--set {value}")
        except ParameterFileError as error:
            raise LaunchError(str(error), EXIT_USAGE) from None
        result.setdefault(node, []).append(assignment)
    return result


def _share(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a share: a number in [0, 1], e.g. 0.01")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tirebench launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--maneuver", default="ramp", help="maneuver preset (default ramp)")
    add_maneuver_set_option(
        parser,
        help="maneuver set name or YAML file (default: the parameter set's own, "
        "e.g. the identification procedures' YAML)",
        deprecated=DEPRECATED_MANEUVER_SET,
    )
    add_params_option(parser, deprecated=("--parameters", "--parameter-set"))
    parser.add_argument("--controller", default="backstepping", choices=CONTROLLERS)
    parser.add_argument("--mode", default="lockstep", choices=MODES)
    parser.add_argument(
        "--plant",
        default="simulated",
        choices=PLANTS,
        help="the simulated bench, or the hardware driver (the real bench or "
        "`tirebench device-sim`)",
    )
    parser.add_argument("--device", help="with --plant driver: the serial device")
    parser.add_argument(
        "--period",
        type=float,
        default=1e-3,
        help="control period [s] of plant, trajectory and controller (default 1e-3)",
    )
    parser.add_argument("--record", type=Path, help="record the run to this bag directory")
    parser.add_argument(
        "--notes", default="", help="free-form run notes for the bag (tire, surface, ...)"
    )
    parser.add_argument(
        "--run-dir", type=Path, help="where logs go (default runs/<time>-<maneuver>)"
    )
    parser.add_argument(
        "--cold",
        action="store_true",
        help="cold start: i = 0, friction state 0 (default: steady rolling)",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="give up after this many seconds"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.NAME:=VALUE",
        help="extra node parameter, e.g. plant.command_timeout:=0.2 (repeatable; a name the node "
        "does not have stops it)",
    )
    parser.add_argument(
        "--attach",
        action="store_true",
        help="start no nodes: reset, start and follow nodes already running "
        "(started by hand); needs their ROS_DOMAIN_ID in the environment",
    )
    parser.add_argument(
        "--extra-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="before starting, also wait until each bench topic has N more "
        "subscribers (your own monitoring or plotting tools)",
    )
    parser.add_argument(
        "--discovery-range",
        choices=("localhost", "subnet"),
        default="localhost",
        help="DDS discovery: loopback only (default), or the subnet for a bench "
        "whose nodes run on several hosts of its own network",
    )
    parser.add_argument(
        "--static-peers",
        default="",
        metavar="'ADDR;ADDR'",
        help="with --discovery-range subnet: ROS_STATIC_PEERS, the other hosts' addresses "
        "(unicast discovery)",
    )
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NODE=HOST",
        help="run NODE (plant, trajectory, controller, recorder, live_view) on HOST "
        "(repeatable; needs --host-prefix HOST=... and --discovery-range subnet); "
        "default: this host",
    )
    parser.add_argument(
        "--host-prefix",
        action="append",
        default=[],
        metavar="HOST=COMMAND",
        help="the command that runs a command on HOST, e.g. lab-pc='ssh lab-pc' or "
        "ns1='ip netns exec ns1' (repeatable)",
    )
    parser.add_argument(
        "--live",
        metavar="[HOST:]PORT",
        help="serve the run live to Foxglove (WebSocket) on PORT, bound to HOST "
        "(default 127.0.0.1, this machine only); PORT 0 = any free port",
    )
    parser.add_argument(
        "--live-rate",
        type=float,
        default=0.0,
        metavar="HZ",
        help="with --live: at most HZ messages per topic per second of bench time "
        "(default 0 = every message)",
    )
    parser.add_argument(
        "--live-wait",
        type=float,
        default=0.0,
        metavar="S",
        help="with --live: wait up to S seconds for a viewer to subscribe before the run starts",
    )
    parser.add_argument(
        "--max-share",
        type=_share,
        default=DEFAULT_MAX_SHARE,
        metavar="FRACTION",
        help="clipped and late commands and deadline misses make the run invalid "
        f"above this share of its steps (default {DEFAULT_MAX_SHARE:g}); every "
        "trip, e-stop, timed-out step, input fault, device fault or missed "
        "message always does",
    )
    parser.add_argument(
        "--rt-policy",
        choices=("other", "fifo", "rr"),
        help="scheduling policy of plant, trajectory and controller (default: as started); "
        "fifo/rr need root or CAP_SYS_NICE, refused ones are reported on /diagnostics",
    )
    parser.add_argument(
        "--rt-priority",
        type=int,
        metavar="1-99",
        help="priority with --rt-policy fifo|rr (default 10)",
    )
    parser.add_argument(
        "--cpu",
        default="",
        metavar="ROLE=CPUS,...",
        help="cores per process, e.g. plant=0,controller=1,trajectory=1,recorder=0 "
        "(roles plant, trajectory, controller, recorder, live_view, launcher)",
    )
    parser.add_argument(
        "--mlock",
        action="store_true",
        help="plant, trajectory and controller lock their memory (mlockall)",
    )
    parser.add_argument(
        "--gc",
        choices=("default", "manual"),
        default="default",
        help="garbage collector of plant, trajectory and controller: manual = start-up "
        "heap frozen, young collections only off the answer's path (default: Python's own)",
    )
    parser.add_argument(
        "--no-ros2-cli",
        action="store_true",
        help="run the installed executables directly even if ros2 is on PATH",
    )
    return parser


def _live_options(args: argparse.Namespace) -> tuple[tuple[str, int] | None, float]:
    from tirebench_bringup.live_server import LiveViewError, check_rate, parse_address

    try:
        if args.live is None:
            if args.live_rate or args.live_wait:
                raise LiveViewError("--live-rate and --live-wait need --live [HOST:]PORT")
            return None, 0.0
        if not args.live_wait >= 0:
            raise LiveViewError(f"--live-wait must be >= 0 s, got {args.live_wait}")
        return parse_address(args.live), check_rate(args.live_rate)
    except LiveViewError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None


def _realtime_options(args: argparse.Namespace) -> tuple[str, int, dict[str, tuple[int, ...]]]:
    """(policy, priority, cpu layout) checked as the nodes will check them."""
    from tirebench_node.realtime import RealtimeOptionError, RealtimeOptions, parse_cpu_layout

    policy = args.rt_policy or ""
    priority = args.rt_priority
    if priority is None:
        priority = 10 if policy in ("fifo", "rr") else 0
    try:
        RealtimeOptions(policy=policy, priority=priority)
        return policy, priority, parse_cpu_layout(args.cpu)
    except RealtimeOptionError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None


def _placement(args: argparse.Namespace) -> Placement:
    try:
        placement = parse_placement(args.host, args.host_prefix)
    except PlacementError as error:
        raise LaunchError(str(error), EXIT_USAGE) from None
    if placement.node_hosts and args.discovery_range != "subnet":
        raise LaunchError(
            "--host: nodes on other hosts need --discovery-range subnet "
            "(loopback discovery stays on this host)",
            EXIT_USAGE,
        )
    if args.static_peers and args.discovery_range != "subnet":
        raise LaunchError("--static-peers needs --discovery-range subnet", EXIT_USAGE)
    return placement


def config_from_args(args: argparse.Namespace) -> LaunchConfig:
    live, live_rate = _live_options(args)
    rt_policy, rt_priority, cpu_layout = _realtime_options(args)
    placement = _placement(args)
    return LaunchConfig(
        rt_policy=rt_policy,
        rt_priority=rt_priority,
        cpu_layout=cpu_layout,
        mlock=args.mlock,
        gc_mode=args.gc,
        maneuver=args.maneuver,
        maneuver_set=args.maneuver_set,
        parameter_set=args.params,
        controller=args.controller,
        mode=args.mode,
        control_period=args.period,
        plant=args.plant,
        device=args.device,
        run_dir=args.run_dir,
        record=args.record.resolve() if args.record else None,
        notes=args.notes,
        cold_start=args.cold,
        timeout=args.timeout,
        use_ros2_cli=False if args.no_ros2_cli else None,
        attach=args.attach,
        extra_subscribers=args.extra_subscribers,
        discovery_range=args.discovery_range,
        node_parameters=parse_node_parameters(args.set),
        live=live,
        live_rate=live_rate,
        live_wait=args.live_wait,
        max_share=args.max_share,
        placement=placement,
        static_peers=args.static_peers,
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
        if not config.attach:
            checked_parameter_set(
                config.parameter_set
            )  # bad input: stderr, exit 2, no node started
    except LaunchError as error:
        print(f"tirebench launch: {error}", file=sys.stderr)
        return error.exit_code
    return run_launch(config)


if __name__ == "__main__":
    sys.exit(main())
