"""The machine check's result kept per machine, for the report and the launcher (ROS-free).

A machine is its host name, its ``/etc/machine-id`` and its kernel release (a new kernel is a
new platform: PREEMPT_RT or not, other latencies).  Each machine's last check is one JSON file,
``realtime-<digest of the key>.json``, in the cache directory: ``$TIREBENCH_CACHE_DIR`` when
set (the tests), else ``$XDG_CACHE_HOME/tirebench``, else ``~/.cache/tirebench``.  The file
holds the key, the check's date and every figure (:class:`MachineCheck`).

:func:`cached_machine_check` is what a real-time launch reads (it never runs the check), and
:func:`machine_check_record` the summary it keeps in its bag.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from tirebench_bringup.machine_check import MachineCheck

CACHE_DIR_ENV = "TIREBENCH_CACHE_DIR"
MACHINE_ID_FILES = (Path("/etc/machine-id"), Path("/var/lib/dbus/machine-id"))


@dataclass(frozen=True)
class MachineKey:
    """What identifies the platform a check was made on."""

    hostname: str
    machine_id: str
    kernel_release: str

    def digest(self) -> str:
        text = "\n".join((self.hostname, self.machine_id, self.kernel_release))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def machine_key() -> MachineKey:
    """This machine's key ('' for a machine id no file gives)."""
    machine_id = ""
    for path in MACHINE_ID_FILES:
        try:
            machine_id = path.read_text(encoding="utf-8").strip()
        except OSError:
            continue
        if machine_id:
            break
    uname = os.uname()
    return MachineKey(uname.nodename, machine_id, uname.release)


def cache_dir(env: Mapping[str, str] | None = None) -> Path:
    """Where checks are kept (module docstring)."""
    env = os.environ if env is None else env
    if env.get(CACHE_DIR_ENV):
        return Path(env[CACHE_DIR_ENV])
    if env.get("XDG_CACHE_HOME"):
        return Path(env["XDG_CACHE_HOME"]) / "tirebench"
    return Path.home() / ".cache" / "tirebench"


def cache_file(key: MachineKey, directory: Path | None = None) -> Path:
    return (directory or cache_dir()) / f"realtime-{key.digest()}.json"


def write_machine_check(check: MachineCheck, directory: Path | None = None) -> Path:
    """Keep ``check`` as its machine's entry (replacing the last one atomically); its path."""
    key = MachineKey(check.hostname, check.machine_id, check.kernel_release)
    path = cache_file(key, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + f".{os.getpid()}.partial")
    partial.write_text(json.dumps(check.to_json(), indent=2) + "\n", encoding="utf-8")
    os.replace(partial, path)
    return path


class CacheError(ValueError):
    """A cache file that exists but cannot be read as this machine's check."""


def read_machine_check(key: MachineKey, directory: Path | None = None) -> MachineCheck | None:
    """The check kept for ``key``; None when there is none.

    Raises:
        CacheError: the file is unreadable, not a check, or another machine's.
    """
    path = cache_file(key, directory)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as error:
        raise CacheError(f"{path}: cannot be read ({error})") from None
    try:
        check = MachineCheck.from_json(json.loads(text))
    except ValueError as error:  # json.JSONDecodeError is one
        raise CacheError(f"{path}: not a machine check ({error})") from None
    if (check.hostname, check.machine_id, check.kernel_release) != (
        key.hostname,
        key.machine_id,
        key.kernel_release,
    ):
        raise CacheError(f"{path}: holds the check of another machine or kernel")
    return check


def cached_machine_check() -> MachineCheck | None:
    """This machine's last check, or None when it has none (or none that can be read)."""
    try:
        return read_machine_check(machine_key())
    except CacheError:
        return None


def machine_check_record(check: MachineCheck | None) -> dict[str, object]:
    """The figures a real-time run keeps beside its own (its bag's configuration): the
    check's date, the largest rate held and, per policy and rate, late share, timed-out
    ticks, unanswered samples and round-trip p99; ``{"cached": False}`` without a check."""
    if check is None:
        return {
            "cached": False,
            "note": "no machine check cached for this machine: tirebench doctor realtime",
        }
    held = check.held
    return {
        "cached": True,
        "date": check.date,
        "kernel_release": check.kernel_release,
        "held_rate_hz": held.rate_hz,
        "held_policy": held.policy,
        "missing": check.missing,
        "ping_pong": [
            {
                "policy": run.policy,
                "rate_hz": run.rate_hz,
                "late_share": run.late_share,
                "timed_out": run.timed_out,
                "unanswered": run.unanswered,
                "round_trip_p99_us": run.round_trip.p99_us,
            }
            for run in check.ping_pong
        ],
    }
