"""Hosts of the test's own: Linux network namespaces joined by one switch (issue 23).

:class:`TestHosts` makes one network namespace per host and one more that is
the switch: a bridge whose ports are the far ends of one veth pair per host.
Each host has its end as ``eth0`` with one address of 198.18.23.0/24 (the
benchmarking range 198.18.0.0/15, RFC 2544) and loopback up.  No veth end
and no address is ever in the machine's own namespace, and nothing there is
changed except a counter-only nftables table of this module's own
(:class:`OwnNamespaceCounter`, policy accept, removed afterwards) that counts
198.18.0.0/15 packets the machine itself sees: it must stay at 0.

Names start with ``tbh-<pid>-`` (namespaces) and ``tbh_<pid>_`` (the nftables
table): :func:`remove_stale` deletes those of processes that are gone, so an
interrupted run (SIGKILL, a crash) is cleaned up by the next.

DDS is configured as a lab would (:meth:`TestHosts.ros_settings`): the same
ROS_DOMAIN_ID everywhere, ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` with
``ROS_STATIC_PEERS`` the hosts' unicast addresses, and a Fast DDS profile
(``FASTRTPS_DEFAULT_PROFILES_FILE``) with one UDPv4 transport and the built-in
ones off, so no shared-memory segment carries a sample past the link, and
discovery by unicast only (no multicast group).  Reliable writers heartbeat
every 20 ms so that a lost sample of the lockstep ping-pong is repaired at
once rather than at Fast DDS's default 3 s.

Link faults: :meth:`TestHosts.drop_share` (an nftables ``numgen random``
drop rule inside a host's namespace, both directions) and
:meth:`TestHosts.link_down` (``ip link set eth0 down`` inside it).
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

BENCHMARK_RANGE = ipaddress.IPv4Network("198.18.0.0/15")
SUBNET = ipaddress.IPv4Network("198.18.23.0/24")
NAME_PREFIX = "tbh-"  # network namespaces of this module: tbh-<pid>-<host>
TABLE_PREFIX = "tbh_"  # nftables tables of this module: tbh_<pid>_<what>

FAST_DDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_over_the_link</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="tirebench_test_hosts" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_over_the_link</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4/></locator>
        </metatrafficUnicastLocatorList>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="tirebench_test_hosts_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>20000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


_UDP_ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind((sys.argv[1], 47123))
print("bound", flush=True)
data, peer = s.recvfrom(64)
s.sendto(data, peer)
"""
_UDP_SEND = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.settimeout(5)
s.sendto(b"tirebench", (sys.argv[1], 47123))
assert s.recvfrom(64)[0] == b"tirebench"
"""


class HostsUnavailable(RuntimeError):
    """Network namespaces cannot be made here (the message says why): the tests skip."""


def _run(command: Sequence[str], check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(list(command), capture_output=True, text=True, timeout=30)
    if check and result.returncode != 0:
        raise RuntimeError(
            f"{' '.join(command)} failed ({result.returncode}): {result.stderr.strip()}"
        )
    return result


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _add_namespace(name: str) -> None:
    """A new network namespace without IPv6 (no link-local fe80:: addresses: IPv4 of
    198.18.0.0/15 is the only address family on the links)."""
    _run(["ip", "netns", "add", name])
    _run(["ip", "netns", "exec", name, "sysctl", "-q", "-w",
          "net.ipv6.conf.all.disable_ipv6=1", "net.ipv6.conf.default.disable_ipv6=1"])  # fmt: skip


def namespaces() -> list[str]:
    result = _run(["ip", "netns", "list"], check=False)
    return [line.split()[0] for line in result.stdout.splitlines() if line.strip()]


def remove_stale() -> list[str]:
    """Delete this module's namespaces and nftables tables left by processes that are gone."""
    removed = []
    for name in namespaces():
        match = re.fullmatch(rf"{NAME_PREFIX}(\d+)-\w+", name)
        if match and not _pid_alive(int(match.group(1))):
            _run(["ip", "netns", "delete", name], check=False)
            removed.append(name)
    if shutil.which("nft"):
        listed = _run(["nft", "-j", "list", "tables"], check=False)
        try:
            entries = json.loads(listed.stdout or "{}").get("nftables", [])
        except json.JSONDecodeError:
            entries = []
        for entry in entries:
            table = entry.get("table")
            if not table:
                continue
            match = re.fullmatch(rf"{TABLE_PREFIX}(\d+)_\w+", table["name"])
            if match and not _pid_alive(int(match.group(1))):
                _run(["nft", "delete", "table", table["family"], table["name"]], check=False)
                removed.append(f"nft {table['family']} {table['name']}")
    return removed


def ensure_nft(install: bool = True) -> str | None:
    """The path of ``nft``; Debian's nftables is installed with apt-get if missing and we are
    root.  None (and the reason printed by the caller) if it cannot be had."""
    found = shutil.which("nft")
    if found or not install or os.geteuid() != 0 or not shutil.which("apt-get"):
        return found
    subprocess.run(
        ["apt-get", "install", "-y", "--no-install-recommends", "nftables"],
        capture_output=True,
        timeout=300,
        check=False,
    )
    return shutil.which("nft")


@dataclass
class Host:
    name: str
    namespace: str
    address: ipaddress.IPv4Address

    @property
    def prefix(self) -> list[str]:
        """The command prefix that runs a command on this host."""
        return ["ip", "netns", "exec", self.namespace]


@dataclass
class TestHosts:
    """One namespace per host on one switch (module docstring); :meth:`close` removes them."""

    names: Sequence[str]
    hosts: dict[str, Host] = field(default_factory=dict)
    switch: str = ""
    profile: Path | None = None
    _tables: list[tuple[str, str]] = field(default_factory=list)  # (namespace, table)

    def __post_init__(self) -> None:
        tag = f"{NAME_PREFIX}{os.getpid()}"
        self.switch = f"{tag}-sw"
        addresses = SUBNET.hosts()
        for name in self.names:
            if not re.fullmatch(r"[a-z][a-z0-9]{0,7}", name):
                raise ValueError(f"host name {name!r}: 1-8 lower-case letters and digits")
            address = next(addresses)
            assert address in BENCHMARK_RANGE
            self.hosts[name] = Host(name, f"{tag}-{name}", address)

    # -- set-up and tear-down -------------------------------------------------
    def create(self, directory: Path) -> None:
        """Make the namespaces, the switch and the links; write the Fast DDS profile."""
        _add_namespace(self.switch)
        ns = ["ip", "-n", self.switch]
        _run([*ns, "link", "set", "lo", "up"])
        _run([*ns, "link", "add", "br0", "type", "bridge"])
        _run([*ns, "link", "set", "br0", "up"])
        for host in self.hosts.values():
            _add_namespace(host.namespace)
            port = f"p-{host.name}"
            # Both ends are made inside namespaces of ours: the switch's port here, the host's
            # eth0 straight into its namespace (never in the machine's own).
            _run([*ns, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns",
                  host.namespace])  # fmt: skip
            _run([*ns, "link", "set", port, "master", "br0"])
            _run([*ns, "link", "set", port, "up"])
            inside = ["ip", "-n", host.namespace]
            _run([*inside, "link", "set", "lo", "up"])
            _run([*inside, "addr", "add", f"{host.address}/{SUBNET.prefixlen}", "dev", "eth0"])
            _run([*inside, "link", "set", "eth0", "up"])
        self.profile = directory / "fastdds_test_hosts.xml"
        self.profile.write_text(FAST_DDS_PROFILE)

    def close(self) -> None:
        for namespace, table in self._tables:
            _run(["ip", "netns", "exec", namespace, "nft", "delete", "table", "inet", table],
                 check=False)  # fmt: skip
        self._tables.clear()
        for host in self.hosts.values():
            _run(["ip", "netns", "delete", host.namespace], check=False)
        if self.switch:
            _run(["ip", "netns", "delete", self.switch], check=False)

    def check_reachable(self) -> None:
        """A UDP datagram from the first host comes back from every other (the switch works)."""
        first = next(iter(self.hosts.values()))
        for host in list(self.hosts.values())[1:]:
            echo = subprocess.Popen(
                [*host.prefix, sys.executable, "-c", _UDP_ECHO, str(host.address)],
                stdout=subprocess.PIPE,
                text=True,
            )
            try:
                assert echo.stdout is not None
                echo.stdout.readline()  # bound
                _run([*first.prefix, sys.executable, "-c", _UDP_SEND, str(host.address)])
            finally:
                echo.kill()
                echo.wait()

    # -- DDS as a lab configures it ---------------------------------------------
    def static_peers(self) -> str:
        return ";".join(str(h.address) for h in self.hosts.values())

    def ros_settings(self, domain_id: int) -> dict[str, str]:
        assert self.profile is not None
        return {
            "ROS_DOMAIN_ID": str(domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
            "ROS_STATIC_PEERS": self.static_peers(),
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(self.profile),
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        }

    # -- the link and its faults -------------------------------------------------
    def counters(self, name: str) -> dict[str, int]:
        """Packets and bytes through a host's eth0 (its veth end), as the kernel counts them."""
        result = _run(["ip", "-n", self.hosts[name].namespace, "-j", "-s", "link", "show", "eth0"])
        stats = json.loads(result.stdout)[0]["stats64"]
        return {
            "rx_packets": int(stats["rx"]["packets"]),
            "tx_packets": int(stats["tx"]["packets"]),
            "rx_bytes": int(stats["rx"]["bytes"]),
            "tx_bytes": int(stats["tx"]["bytes"]),
        }

    def drop_share(self, name: str, percent: int) -> None:
        """Drop ``percent`` % of the UDP packets into and out of host ``name``, at random."""
        host = self.hosts[name]
        table = f"{TABLE_PREFIX}{os.getpid()}_loss"
        ruleset = f"""
table inet {table} {{
    chain incoming {{
        type filter hook input priority 0; policy accept;
        iifname "eth0" meta l4proto udp numgen random mod 100 < {percent} counter drop
    }}
    chain outgoing {{
        type filter hook output priority 0; policy accept;
        oifname "eth0" meta l4proto udp numgen random mod 100 < {percent} counter drop
    }}
}}
"""
        subprocess.run([*host.prefix, "nft", "-f", "-"], input=ruleset, text=True, check=True,
                       capture_output=True, timeout=30)  # fmt: skip
        self._tables.append((host.namespace, table))

    def remove_loss(self, name: str) -> None:
        """Remove host ``name``'s loss rule."""
        namespace = self.hosts[name].namespace
        table = f"{TABLE_PREFIX}{os.getpid()}_loss"
        _run(["ip", "netns", "exec", namespace, "nft", "delete", "table", "inet", table])
        self._tables.remove((namespace, table))

    def dropped(self, name: str) -> int:
        """Packets the loss rule of host ``name`` dropped so far."""
        table = f"{TABLE_PREFIX}{os.getpid()}_loss"
        result = _run([*self.hosts[name].prefix, "nft", "-j", "list", "table", "inet", table])
        total = 0
        for entry in json.loads(result.stdout)["nftables"]:
            for expression in entry.get("rule", {}).get("expr", []):
                if "counter" in expression:
                    total += int(expression["counter"]["packets"])
        return total

    def link_down(self, name: str) -> None:
        """Take host ``name``'s link down from inside its namespace."""
        _run(["ip", "-n", self.hosts[name].namespace, "link", "set", "eth0", "down"])


class OwnNamespaceCounter:
    """Counts, in the machine's own namespace, packets from or to 198.18.0.0/15 (must stay 0).

    A table of this module's own with counter rules only (policy accept: it changes
    nothing), removed by :meth:`close`."""

    def __init__(self) -> None:
        self.table = f"{TABLE_PREFIX}{os.getpid()}_guard"
        chains = "\n".join(
            f"""    chain {hook} {{
        type filter hook {hook} priority 0; policy accept;
        ip saddr {BENCHMARK_RANGE} counter
        ip daddr {BENCHMARK_RANGE} counter
    }}"""
            for hook in ("input", "output", "forward")
        )
        subprocess.run(["nft", "-f", "-"], input=f"table inet {self.table} {{\n{chains}\n}}\n",
                       text=True, check=True, capture_output=True, timeout=30)  # fmt: skip

    def packets(self) -> int:
        result = _run(["nft", "-j", "list", "table", "inet", self.table])
        total = 0
        for entry in json.loads(result.stdout)["nftables"]:
            for expression in entry.get("rule", {}).get("expr", []):
                if "counter" in expression:
                    total += int(expression["counter"]["packets"])
        return total

    def close(self) -> None:
        _run(["nft", "delete", "table", "inet", self.table], check=False)


def unavailable_reason() -> str | None:
    """Why hosts of our own cannot be made here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root (the tests run as root in CI)"
    if not shutil.which("ip"):
        return "no `ip` command (iproute2)"
    probe = f"{NAME_PREFIX}{os.getpid()}-probe"
    result = _run(["ip", "netns", "add", probe], check=False)
    if result.returncode != 0:
        return f"cannot create a network namespace: {result.stderr.strip()}"
    _run(["ip", "netns", "delete", probe], check=False)
    return None


@contextmanager
def test_hosts(names: Sequence[str], directory: Path) -> Iterator[TestHosts]:
    """The hosts, removed afterwards whatever happens (stale ones of dead runs first)."""
    remove_stale()
    reason = unavailable_reason()
    if reason is not None:
        raise HostsUnavailable(reason)
    hosts = TestHosts(names)
    try:
        hosts.create(directory)
        hosts.check_reachable()
        yield hosts
    finally:
        hosts.close()
