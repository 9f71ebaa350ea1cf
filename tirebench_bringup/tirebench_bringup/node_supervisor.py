"""The node processes of one launch: started in order, watched, stopped, and why one ended.

Each node runs as its own process group (:mod:`tirebench_bringup.node_process`),
with ``-p lifeline:=<run id>`` so that it stops by itself once the launcher's
heartbeat is gone, and on this host ``-p lifeline_pid:=<this process>`` so
that it stops as soon as the launcher's process ends; a node on another host
runs through that host's command prefix (:mod:`tirebench_bringup.hosts`) and is
still this launcher's process, log and lifeline.  The recorder starts first
(it must be subscribed before anything is published) and stops last (it must
see every message).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path

from tirebench_bringup.effective_parameters import parameter_file, write_effective_configuration
from tirebench_bringup.hosts import lost_link_detail
from tirebench_bringup.launch_config import (
    CONTROLLER,
    DRIVER,
    LIVE_VIEW,
    PLANT,
    RECORDER,
    RECORDER_WRITE_FAILED,
    TRAJECTORY,
    LaunchConfig,
    NodeSpec,
)
from tirebench_bringup.launch_errors import EXIT_NODE_FAILED, LaunchError
from tirebench_bringup.node_assignments import launcher_assignments, support_priority, yaml_string
from tirebench_bringup.node_process import NodeProcess, node_command
from tirebench_bringup.run_guard import run_hex
from tirebench_bringup.verdict import RunEvent
from tirebench_node import realtime, topic_names
from tirebench_node.matched_publishers import matched_count


class NodeSupervisor:
    """Starts, checks and stops the nodes of one launch.

    Args:
        config: the launch.
        run_id: the run's id (each node's ``lifeline``, the recorder's ``run_id``).
        run_dir: the run directory (``logs/<node>.log``, the effective configuration).
        say: the launcher's output.
    """

    def __init__(
        self, config: LaunchConfig, run_id: int, run_dir: Path, say: Callable[[str], None]
    ) -> None:
        self.config = config
        self.run_id = run_id
        self.run_dir = run_dir
        self.say = say
        self.processes: dict[str, NodeProcess] = {}
        self.specs: dict[str, NodeSpec] = {}  # what each started process is

    def node_arguments(self, spec: NodeSpec, params_file: Path) -> list[str]:
        # The live view serves topics: it takes no bench parameter set.
        args = [] if spec is LIVE_VIEW else ["--params-file", str(params_file)]
        spec_name = "driver" if spec is DRIVER else spec.name
        own = launcher_assignments(self.config, spec_name, params_file)
        if spec is RECORDER:
            own.append(f"run_id:={yaml_string(run_hex(self.run_id))}")
        own.append(f"lifeline:={yaml_string(run_hex(self.run_id))}")
        if self.config.placement.host_of(spec.name) is None:
            # On this host the node also watches this process, which load cannot delay
            # (tirebench_node.lifeline_watch); on another one the heartbeat is its lifeline.
            own.append(f"lifeline_pid:={os.getpid()}")
        for assignment in own + self.config.node_parameters.get(spec.name, []):
            args += ["-p", assignment]
        return args

    def start_nodes(self, env: Mapping[str, str]) -> None:
        """Start the launch's nodes in ``env`` (the graph's): the recorder first."""
        params_file = parameter_file(self.config.parameter_set)
        live = [LIVE_VIEW] if self.config.live else []
        if self.config.attach:
            self.say("attaching to nodes already running on this graph")
            specs = live  # a viewer, not a bench node: started for this launch all the same
        else:
            if self.config.record:
                configuration = write_effective_configuration(self.config, self.run_dir)
                self.config.node_parameters.setdefault(RECORDER.name, []).insert(
                    0, f"configuration_file:={yaml_string(str(configuration))}"
                )
            plant = DRIVER if self.config.plant == "driver" else PLANT
            specs = (
                [plant, TRAJECTORY, CONTROLLER] + ([RECORDER] if self.config.record else []) + live
            )
        # The recorder first: it must be subscribed before anything is published.
        for spec in sorted(specs, key=lambda s: s is not RECORDER):
            self._start(spec, params_file, env)
        self.apply_own_realtime()

    def _start(self, spec: NodeSpec, params_file: Path, env: Mapping[str, str]) -> None:
        command = node_command(
            spec.package,
            spec.executable,
            self.node_arguments(spec, params_file),
            env=env,
            use_ros2_cli=self.config.use_ros2_cli,
        )
        # On another host: through that host's prefix (ip netns exec, ssh), still this
        # launcher's process, log and lifeline (tirebench_bringup.hosts).
        placement = self.config.placement
        host = placement.host_of(spec.name)
        command = placement.command_on_host(spec.name, command, env)
        self.specs[spec.name] = spec
        self.processes[spec.name] = NodeProcess.start(
            spec.name, command, self.run_dir / "logs" / f"{spec.name}.log", env=env
        )
        shown = command[: len(placement.prefixes[host]) + 1] if host else command[:3]
        self.say(
            f"started {spec.name}{f' on host {host}' if host else ''}: "
            f"{' '.join(shown)} ... (pid {self.processes[spec.name].process.pid})"
        )

    def apply_own_realtime(self) -> None:
        """``--cpu launcher=...`` and, under fifo/rr, one priority below the control path:
        this process only, after its children started (they would inherit it)."""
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
        """Raise :class:`LaunchError` naming the first node that has exited, with its log's end."""
        for name, process in self.processes.items():
            if not process.is_running():
                if name == RECORDER.name and process.returncode == RECORDER_WRITE_FAILED:
                    raise self._recorder_write_failed(process)
                tail = "\n".join(process.log_text().splitlines()[-15:])
                raise LaunchError(
                    f"node '{name}' exited with status {process.returncode}; "
                    f"last lines of {process.log_path}:\n{tail}",
                    EXIT_NODE_FAILED,
                    node=name,
                )

    def wait_for_inputs(
        self, publishers: Mapping[str, int], timeout: float, wait: Callable[[float], None]
    ) -> None:
        """Wait until every node started here has logged that its readers matched all the
        publishers of its inputs (``publishers``: full topic name -> the graph's count).

        That this launcher sees a publisher and a subscription does not mean they have matched
        each other: discovery is per participant, and a VOLATILE sample sent before the
        reader's match is lost to it (a plant's state 0 lost so stalls the run).  Nodes attached
        by hand are not started here and are not waited for.

        Raises:
            LaunchError: a node exited, or an input was not matched within ``timeout`` s.
        """
        self.wait_until_none(
            lambda: self._unmatched_inputs(publishers),
            timeout,
            wait,
            lambda missing: f"inputs not matched after {timeout:g} s: " + "; ".join(missing),
        )

    def wait_until_none(
        self,
        missing: Callable[[], list[str]],
        timeout: float,
        wait: Callable[[float], None],
        describe: Callable[[list[str]], str],
    ) -> None:
        """Wait until ``missing()`` is empty, ``wait``-ing 0.1 s between looks; the nodes'
        processes are checked meanwhile.

        Raises:
            LaunchError: a node exited, or after ``timeout`` s, ``describe`` of what is missing.
        """
        deadline = time.monotonic() + timeout
        while still := missing():
            self.check_processes()
            if time.monotonic() > deadline:
                raise LaunchError(describe(still), EXIT_NODE_FAILED)
            wait(0.1)

    def _unmatched_inputs(self, publishers: Mapping[str, int]) -> list[str]:
        missing = []
        for name, spec in self.specs.items():
            log_text = self.processes[name].log_text()
            for topic in spec.inputs:
                full = f"/{topic_names.NAMESPACE}/{topic}"
                matched, wanted = matched_count(log_text, full) or 0, publishers.get(full, 1)
                if matched < wanted:
                    missing.append(f"{name} matched {matched} of {wanted} publisher(s) of {full}")
        return missing

    def _recorder_write_failed(self, process: NodeProcess) -> LaunchError:
        # The recorder's own cause (disk full, I/O error) is its last error line.
        cause = next(
            (
                line.split("recorder: ", 1)[1]
                for line in reversed(process.log_text().splitlines())
                if "recorder: " in line and ("ENOSPC" in line or "writing" in line)
            ),
            "the bag could not be written",
        )
        return LaunchError(
            f"recorder could not write the bag ({cause}); the run is invalid: its "
            f"recording stops there; the bag {self.config.record} is recoverable up to "
            f"that point with: tirebench recover {self.config.record}",
            EXIT_NODE_FAILED,
            node=RECORDER.name,
        )

    def stop_all(self) -> dict[str, int]:
        """Stop every process, the recorder last (so it sees every message); their statuses."""
        codes = {}
        for name in [n for n in self.processes if n != RECORDER.name] + [
            n for n in self.processes if n == RECORDER.name
        ]:
            codes[name] = self.processes[name].stop()
        return codes

    # -- why a node ended ----------------------------------------------------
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
