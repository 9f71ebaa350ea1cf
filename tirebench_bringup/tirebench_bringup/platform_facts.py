"""What this PC offers a real-time process, read from the kernel and tried (ROS-free).

- The kernel: PREEMPT_RT when ``/sys/kernel/realtime`` reads 1 or ``uname -v`` names it;
  otherwise the preemption model as ``uname -v``, the kernel command line's ``preempt=`` and
  (when readable) ``/sys/kernel/debug/sched/preempt`` say.
- Isolated cores: ``/sys/devices/system/cpu/isolated`` and ``…/nohz_full``.
- SCHED_FIFO: tried — a short-lived thread of this process switches itself to SCHED_FIFO at
  the bench's priority (10) and straight back; RLIMIT_RTPRIO and root are named with it.
- Memory lock: tried — a child interpreter calls ``mlockall(MCL_CURRENT | MCL_FUTURE)``; it
  counts as available with root or an unlimited RLIMIT_MEMLOCK (a finite limit a bare
  interpreter fits under is still below a node's address space).
- RT throttling: ``/proc/sys/kernel/sched_rt_runtime_us`` of ``sched_rt_period_us``.
"""

from __future__ import annotations

import errno
import os
import resource
import subprocess
import sys
import threading
from pathlib import Path

from tirebench_bringup.machine_check import FIFO_PRIORITY, PlatformFacts

_MLOCK_PROBE = (
    "import ctypes, ctypes.util, sys\n"
    "libc = ctypes.CDLL(ctypes.util.find_library('c') or None, use_errno=True)\n"
    "sys.exit(0 if libc.mlockall(3) == 0 else ctypes.get_errno() or 1)\n"
)


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return ""


def _cpu_list(text: str) -> str:
    return "" if text in ("", "(null)") else text


def preemption_model(
    version: str, cmdline: str, debugfs: str, realtime_flag: str
) -> tuple[bool, str]:
    """(PREEMPT_RT, how the kernel preempts) from ``uname -v``, ``/proc/cmdline``, debugfs'
    ``sched/preempt`` (e.g. ``none voluntary (full)``) and ``/sys/kernel/realtime``."""
    words = version.split()
    preempt_rt = realtime_flag == "1" or "PREEMPT_RT" in words
    models = [w for w in words if w.startswith("PREEMPT")]
    parts = [" ".join(models) if models else "no PREEMPT in uname -v"]
    given = [arg for arg in cmdline.split() if arg.startswith("preempt=")]
    if given:
        parts.append(given[-1])
    active = [w.strip("()") for w in debugfs.split() if w.startswith("(")]
    if active:
        parts.append(f"active: {active[0]}")
    return preempt_rt, ", ".join(parts)


def _limit_text(value: int, unit: int = 1, suffix: str = "") -> str:
    return "unlimited" if value == resource.RLIM_INFINITY else f"{value // unit}{suffix}"


def fifo_permission() -> tuple[bool, str]:
    """Whether a thread may switch to SCHED_FIFO at ``FIFO_PRIORITY``, and why."""
    outcome: list[OSError | None] = []

    def attempt() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
        except OSError as error:
            outcome.append(error)
            return
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))  # at once: a probe only
        outcome.append(None)

    thread = threading.Thread(target=attempt, name="fifo-probe")
    thread.start()
    thread.join()
    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    limit = f"RLIMIT_RTPRIO {_limit_text(soft)}"
    root = os.geteuid() == 0
    error = outcome[0] if outcome else OSError(errno.EAGAIN, "the probe thread did not run")
    if error is None:
        return True, f"root; {limit}" if root else limit
    name = errno.errorcode.get(error.errno or 0, "error")
    return False, f"a thread was refused: {name}; {limit}; {'root' if root else 'not root'}"


def mlock_permission() -> tuple[bool, str]:
    """Whether a process may lock all its memory (module docstring), and why."""
    soft, _hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    limit = f"RLIMIT_MEMLOCK {_limit_text(soft, 1 << 20, ' MiB')}"
    try:
        status = subprocess.run(
            [sys.executable, "-c", _MLOCK_PROBE], capture_output=True, timeout=30, check=False
        ).returncode
    except (OSError, subprocess.TimeoutExpired) as error:
        return False, f"the probe did not run ({error}); {limit}"
    root = os.geteuid() == 0
    if status != 0:
        name = errno.errorcode.get(status, f"status {status}")
        return False, f"mlockall refused in a child: {name}; {limit}"
    if root:
        return True, f"root: {limit} does not bind"
    if soft == resource.RLIM_INFINITY:
        return True, limit
    return False, f"{limit}: a bare interpreter fits, a node's address space may not"


def read_platform_facts(root: Path = Path("/")) -> PlatformFacts:
    """This machine's facts (``root``: where ``/sys`` and ``/proc`` are read from)."""
    uname = os.uname()
    preempt_rt, preemption = preemption_model(
        uname.version,
        _read(root / "proc/cmdline"),
        _read(root / "sys/kernel/debug/sched/preempt"),
        _read(root / "sys/kernel/realtime"),
    )
    fifo, fifo_detail = fifo_permission()
    mlock, mlock_detail = mlock_permission()

    def integer(path: str, missing: int) -> int:
        try:
            return int(_read(root / path))
        except ValueError:
            return missing

    return PlatformFacts(
        hostname=uname.nodename,
        kernel_release=uname.release,
        kernel_version=uname.version,
        preempt_rt=preempt_rt,
        preemption=preemption,
        cpu_count=os.cpu_count() or 0,
        isolated_cpus=_cpu_list(_read(root / "sys/devices/system/cpu/isolated")),
        nohz_full_cpus=_cpu_list(_read(root / "sys/devices/system/cpu/nohz_full")),
        fifo_permitted=fifo,
        fifo_detail=fifo_detail,
        mlock_permitted=mlock,
        mlock_detail=mlock_detail,
        rt_runtime_us=integer("proc/sys/kernel/sched_rt_runtime_us", -1),
        rt_period_us=integer("proc/sys/kernel/sched_rt_period_us", 0),
        niceness=os.nice(0),
    )
