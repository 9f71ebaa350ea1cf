"""The environment every tirebench ROS process runs in: loopback-only DDS, own domain.

On the machines this project runs on, DDS must never leave loopback, and
parallel runs (tests, CI, launches) must not see each other's graphs.  The
launcher, the test harness and ``tools/env.sh`` all get their settings here
(``env.sh`` mirrors ``interactive_domain_id`` in shell).

Domain IDs: ROS 2 documents 0–101 as free of port collisions on Linux.  An
interactive shell of a checkout uses one ID in 1–50 derived from the
checkout's path (so all its shells share a graph); automated runs claim one of
51–101 with an exclusive file lock held for the life of the run, so two runs
on one machine never share an ID.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO

LOOPBACK_SETTINGS: Mapping[str, str] = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    # An empty static peer list: nothing but loopback discovery.
    "ROS_STATIC_PEERS": "",
}
AUTOMATED_DOMAIN_IDS = range(51, 102)
INTERACTIVE_DOMAIN_IDS = range(1, 51)
_LOCK_DIR = Path(tempfile.gettempdir()) / "tirebench-ros-domains"


def interactive_domain_id(checkout: Path) -> int:
    """The domain ID ``tools/env.sh`` gives the shells of one checkout."""
    digest = zlib.crc32(str(checkout.resolve()).encode())
    return INTERACTIVE_DOMAIN_IDS.start + digest % len(INTERACTIVE_DOMAIN_IDS)


@dataclass
class DomainClaim:
    """An exclusively held ROS domain ID; release it (or let the process end)."""

    domain_id: int
    _lock_file: IO[str] | None

    def release(self) -> None:
        if self._lock_file is not None:
            fcntl.flock(self._lock_file, fcntl.LOCK_UN)
            self._lock_file.close()
            self._lock_file = None


def claim_domain_id() -> DomainClaim:
    """Claim a domain ID no other automated run on this machine holds.

    Raises:
        RuntimeError: every ID of ``AUTOMATED_DOMAIN_IDS`` is held.
    """
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    ids = list(AUTOMATED_DOMAIN_IDS)
    # Start at a pid-dependent place so that concurrent runs rarely contend.
    start = os.getpid() % len(ids)
    for domain_id in ids[start:] + ids[:start]:
        lock_file = open(_LOCK_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115 (held open)
        try:
            fcntl.flock(lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock_file.close()
            continue
        lock_file.write(f"{os.getpid()}\n")
        lock_file.flush()
        return DomainClaim(domain_id, lock_file)
    raise RuntimeError(
        f"all ROS domain IDs {AUTOMATED_DOMAIN_IDS.start}-{AUTOMATED_DOMAIN_IDS.stop - 1} "
        f"are held by other tirebench runs (locks in {_LOCK_DIR})"
    )


def ros_environment(
    domain_id: int,
    base: Mapping[str, str] | None = None,
    discovery_range: str = "localhost",
    static_peers: str = "",
) -> dict[str, str]:
    """A process environment for one isolated ROS graph: loopback-only by default.

    ``discovery_range="subnet"`` is for a bench whose nodes run on several
    hosts of its own network (README, "Across machines"); never on these
    development machines.  ``static_peers`` (``ROS_STATIC_PEERS``, addresses
    separated by ``;``) only with it: unicast discovery of the other hosts.
    """
    env = dict(os.environ if base is None else base)
    env.update(LOOPBACK_SETTINGS)
    if discovery_range == "subnet":
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        if static_peers:
            env["ROS_STATIC_PEERS"] = static_peers
        else:
            env.pop("ROS_STATIC_PEERS", None)
    elif static_peers:
        raise ValueError(
            "static peers need the subnet discovery range (hosts of their own network)"
        )
    elif discovery_range != "localhost":
        raise ValueError(
            f"discovery range must be 'localhost' or 'subnet', got {discovery_range!r}"
        )
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def check_loopback_only(env: Mapping[str, str]) -> None:
    """Raise if ``env`` would let DDS discovery leave loopback."""
    if env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        raise RuntimeError(
            "ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST on these machines "
            f"(is {env.get('ROS_AUTOMATIC_DISCOVERY_RANGE')!r}); source tools/env.sh"
        )
    if env.get("ROS_STATIC_PEERS", ""):
        raise RuntimeError(f"ROS_STATIC_PEERS must be empty (is {env['ROS_STATIC_PEERS']!r})")
    if "ROS_DOMAIN_ID" not in env:
        raise RuntimeError("ROS_DOMAIN_ID is not set; source tools/env.sh")
