"""Where the launcher's nodes run: one host per node, a command prefix per host.

``tirebench launch --host plant=bench-pc --host-prefix bench-pc='ssh bench-pc'``
starts the plant through ``ssh bench-pc``; in the tests the prefix is
``ip netns exec <namespace>`` (hosts of the test's own, README "Across
machines").  A node without ``--host`` runs on the launcher's host, as before.

The launcher still owns every node: the prefixed command is the process it
starts, signals and reaps (:mod:`tirebench_bringup.node_process`), its output
is the node's log, and the node watches the launcher's lifeline, so a node on
a host the launcher can no longer reach stops by itself within 2 s (a
``ssh`` that dies does not take the remote process with it; the lifeline
does).

The remote command is ``<prefix> env <ROS settings> <node command>``: the ROS
graph settings (``ROS_*``, ``RMW_*``, Fast DDS's, ``AMENT_PREFIX_PATH``) go
with it because ``ssh`` does not forward the environment.  A prefix whose
program is ``ssh`` hands its command to the remote shell, so each word is
quoted for it (``ROS_STATIC_PEERS`` holds ``;``); any other prefix
(``ip netns exec``, ``sudo -E``, ...) runs the words as they are.  The node
executable's path is the launcher host's: the other hosts need the same
install at the same path (a lab image, or a shared file system).
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import PurePath

#: The nodes the launcher starts and that ``--host`` may place.
PLACEABLE_NODES = ("plant", "trajectory", "controller", "recorder", "live_view")
#: Environment variables a node on another host needs to join the launcher's graph (and where
#: its command key comes from: its standard input, which the prefix forwards).
FORWARDED_PREFIXES = (
    "ROS_",
    "RMW_",
    "FASTRTPS_",
    "FASTDDS_",
    "AMENT_PREFIX_PATH",
    "TIREBENCH_COMMAND_KEY_FILE",
)


class PlacementError(ValueError):
    """A ``--host`` or ``--host-prefix`` value that cannot be used (the message says why)."""


@dataclass(frozen=True)
class Placement:
    """Which host each node runs on and how a command reaches each host.

    Attributes:
        node_hosts: node name -> host name (nodes not named run on the launcher's host).
        prefixes: host name -> the command words that run a command there.
    """

    node_hosts: Mapping[str, str] = field(default_factory=dict)
    prefixes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def host_of(self, node: str) -> str | None:
        """The host ``node`` runs on, or None for the launcher's own."""
        return self.node_hosts.get(node)

    def command_on_host(
        self, node: str, command: Sequence[str], env: Mapping[str, str]
    ) -> list[str]:
        """The command that starts ``command`` (one node) on its host; unchanged on this one."""
        host = self.host_of(node)
        if host is None:
            return list(command)
        prefix = list(self.prefixes[host])
        settings = [
            f"{key}={value}"
            for key, value in sorted(env.items())
            if key.startswith(FORWARDED_PREFIXES)
        ]
        words = ["env", *settings, *command]
        if PurePath(prefix[0]).name == "ssh":
            words = [shlex.quote(word) for word in words]
        return prefix + words


def parse_placement(hosts: Sequence[str], prefixes: Sequence[str]) -> Placement:
    """``--host NODE=HOST`` and ``--host-prefix HOST=COMMAND`` values, checked together.

    Raises:
        PlacementError: a malformed value, an unknown node, a node placed twice, a host
            without a prefix, or a prefix of a host no node runs on.
    """
    node_hosts: dict[str, str] = {}
    for value in hosts:
        node, sep, host = value.partition("=")
        node, host = node.strip(), host.strip()
        if not sep or not node or not host:
            raise PlacementError(f"--host {value!r}: expected NODE=HOST, e.g. controller=lab-pc")
        if node not in PLACEABLE_NODES:
            raise PlacementError(
                f"--host {value!r}: unknown node {node!r}; one of {', '.join(PLACEABLE_NODES)}"
            )
        if node in node_hosts:
            raise PlacementError(
                f"--host {value!r}: {node} is already placed on {node_hosts[node]!r}"
            )
        node_hosts[node] = host
    host_prefixes: dict[str, tuple[str, ...]] = {}
    for value in prefixes:
        host, sep, command = value.partition("=")
        host = host.strip()
        try:
            words = tuple(shlex.split(command))
        except ValueError as error:
            raise PlacementError(f"--host-prefix {value!r}: {error}") from None
        if not sep or not host or not words:
            raise PlacementError(
                f"--host-prefix {value!r}: expected HOST=COMMAND, e.g. lab-pc='ssh lab-pc'"
            )
        if host in host_prefixes:
            raise PlacementError(f"--host-prefix {value!r}: host {host!r} has a prefix already")
        host_prefixes[host] = words
    for node, host in node_hosts.items():
        if host not in host_prefixes:
            raise PlacementError(
                f"--host {node}={host}: no --host-prefix {host}=COMMAND says how to run a "
                f"command on {host!r} (e.g. 'ssh {host}')"
            )
    unused = sorted(set(host_prefixes) - set(node_hosts.values()))
    if unused:
        raise PlacementError(
            f"--host-prefix for {', '.join(map(repr, unused))}: no --host places a node there"
        )
    return Placement(node_hosts, host_prefixes)


def lost_link_detail(node: str, host: str, log_text: str) -> str | None:
    """Why a node on another host ended, if its log says the launcher's lifeline was lost.

    A node that stopped because it no longer heard the launcher while the launcher was
    still sending its heartbeat was cut off from it: the link to its host is lost."""
    for line in reversed(log_text.splitlines()):
        if "lifeline of launcher run" in line and " lost" in line:
            return (
                f"the link to host {host!r} was lost: the {node} there stopped hearing the "
                f"launcher's lifeline and stopped itself ({line.strip()})"
            )
    return None
