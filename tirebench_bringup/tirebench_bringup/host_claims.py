"""This host's claims of a namespace: one file per live launch, each held with ``fcntl.flock``.

Launches of one network namespace share one loopback, so two that use the
same ROS domain and namespace share one graph: their claims live in one
directory, :func:`claims_dir` (this user's runtime directory, keyed by the
network namespace, the domain and the namespace).  Each launch writes its
claim (:class:`tirebench_bringup.run_claim.Claim`) into ``<run id>.claim``
and holds an exclusive ``flock`` on it for its life; a file whose lock can
be taken belongs to a launch that has ended (the kernel frees the lock
however it ended, SIGKILL too) and is removed.  Read at once, with no
discovery: of two launches on one host, the later one refuses as soon as it
has written its claim, before it joins the graph.

Not one exclusive lock per namespace: the first to take it would be the
first through its imports, not the first started
(:mod:`tirebench_bringup.run_claim`).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
import time
from pathlib import Path
from typing import IO

from tirebench_bringup.run_claim import Claim


def runtime_dir() -> Path:
    """This user's runtime directory for tirebench (``$XDG_RUNTIME_DIR/tirebench``, else
    ``<tmp>/tirebench-<uid>``)."""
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


def claims_dir(domain_id: int, namespace: str, base: Path | None = None) -> Path:
    """Where the claims of ``namespace`` on ``domain_id`` in this network namespace live."""
    name = namespace.strip("/").replace("/", "_") or "root"
    return (base or runtime_dir()) / "claims" / f"{network_namespace()}-domain{domain_id}-{name}"


class HostClaims:
    """This launch's claim file in ``directory`` and the live claims of the others there.

    Raises:
        OSError: the directory or the file cannot be written.
    """

    def __init__(self, directory: Path, own: Claim) -> None:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        self.directory = directory
        self.own = own
        self.path = directory / f"{own.run_hex}.claim"
        staged = directory / f".{own.run_hex}.new"
        self._file: IO[str] | None = staged.open("w")
        # Locked before it has its name: a reader never takes a live claim for a dead one.
        fcntl.flock(self._file, fcntl.LOCK_EX)
        self._write(own)
        os.replace(staged, self.path)

    def _write(self, claim: Claim) -> None:
        if self._file is None:
            raise RuntimeError("the claim was released")
        # In place, one write: the fields before the state are the same in both lines, and a
        # reader that catches the write half done cannot parse it (it reads again).
        self._file.seek(0)
        self._file.write(claim.to_line())
        self._file.truncate()
        self._file.flush()

    def mark_running(self) -> None:
        """This launch is past its last check: other launches on this host see it running."""
        self.own = self.own.as_running()
        self._write(self.own)

    def others(self) -> list[Claim]:
        """The claims of the other live launches (files of ended ones are removed)."""
        found = []
        for path in sorted(self.directory.glob("*.claim")):
            if path == self.path:
                continue
            claim = _live_claim(path)
            if claim is not None:
                found.append(claim)
        return found

    def release(self) -> None:
        if self._file is not None:
            self.path.unlink(missing_ok=True)
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None


def _live_claim(path: Path, read_wait: float = 0.2) -> Claim | None:
    """The claim in ``path`` if its launch lives (holds the lock); an ended one's is removed."""
    try:
        file = path.open()
    except FileNotFoundError:
        return None
    with file:
        try:
            fcntl.flock(file, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:  # held: a live launch
            deadline = time.monotonic() + read_wait
            while (claim := Claim.from_line(file.read())) is None:
                if time.monotonic() >= deadline:
                    return None
                time.sleep(0.01)
                file.seek(0)
            return claim
        path.unlink(missing_ok=True)  # nobody holds it: that launch has ended
        return None
