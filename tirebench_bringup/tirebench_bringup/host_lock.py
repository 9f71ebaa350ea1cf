"""The host's side of a run's claim: an exclusive lock per (network namespace, domain, namespace).

Two launches of one network namespace share one loopback, so two that use
the same ROS domain and namespace share one graph.  Each takes an exclusive
``fcntl.flock`` on :func:`lock_path` before it joins the graph and writes
its claim (:class:`tirebench_bringup.run_claim.Claim`) into the file; the
kernel decides at once which of two launches took it — no discovery, no
wait, at any delay between them — and frees it however the holder ends
(SIGKILL too).  The one that finds it held reads the holder's claim and
refuses.  Launches this lock cannot see (other hosts, another user's
runtime directory) are caught by the claim on the graph
(:mod:`tirebench_bringup.run_claim`, :mod:`tirebench_bringup.run_guard`).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
from pathlib import Path
from typing import IO

from tirebench_bringup.run_claim import Claim


class NamespaceTaken(RuntimeError):
    """Another launch holds the namespace: ``holder`` (None if its claim could not be read)."""

    def __init__(self, holder: Claim | None, where: str) -> None:
        self.holder = holder
        self.where = where
        who = holder.describe() if holder is not None else "a launch whose claim is unreadable"
        super().__init__(f"{who} holds {where}")


def runtime_dir() -> Path:
    """This user's runtime directory for tirebench's locks (``$XDG_RUNTIME_DIR/tirebench``,
    else ``<tmp>/tirebench-<uid>``)."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    if base:
        return Path(base) / "tirebench"
    return Path(tempfile.gettempdir()) / f"tirebench-{os.getuid()}"


def network_namespace() -> str:
    """This process's network namespace (the inode of ``/proc/self/ns/net``): one loopback."""
    try:
        return f"net{os.stat('/proc/self/ns/net').st_ino}"
    except OSError:
        return "net"


def lock_path(domain_id: int, namespace: str, directory: Path | None = None) -> Path:
    """The lock file of ``namespace`` on ``domain_id`` in this network namespace."""
    name = namespace.strip("/").replace("/", "_") or "root"
    return (directory or runtime_dir()) / f"{network_namespace()}-domain{domain_id}-{name}.lock"


class HostLock:
    """The host's side of a claim: held until :meth:`release` or the process ends."""

    def __init__(self, path: Path, claim: Claim, file: IO[str]) -> None:
        self.path = path
        self.claim = claim
        self._file: IO[str] | None = file

    @classmethod
    def take(cls, path: Path, run_id: int, where: str, read_wait: float = 0.5) -> HostLock:
        """Take the lock and write this launch's claim into it.

        Raises:
            NamespaceTaken: another process holds it (its claim as it wrote it; the holder
                writes it right after taking the lock, so it is read for up to ``read_wait`` s).
        """
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        file = path.open("a+")  # noqa: SIM115 (held open: the lock lives as long as the file)
        try:
            fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            file.close()
            raise NamespaceTaken(_read_holder(path, read_wait), where) from None
        claim = Claim.now(run_id)
        file.seek(0)
        file.truncate()
        file.write(claim.to_line())
        file.flush()
        return cls(path, claim, file)

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None


def _read_holder(path: Path, wait: float) -> Claim | None:
    deadline = time.monotonic() + wait
    while True:
        try:
            holder = Claim.from_line(path.read_text())
        except OSError:
            holder = None
        if holder is not None or time.monotonic() >= deadline:
            return holder
        time.sleep(0.02)
