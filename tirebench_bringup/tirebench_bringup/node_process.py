"""Start ROS node executables as their own process groups, and always reap them.

The launcher and the test harness start nodes the way ``ros2 run`` does:
``ros2 run <package> <executable> --ros-args ...`` when the ros2 CLI is on
PATH, otherwise the same installed executable found in the ament index
(``<prefix>/lib/<package>/<executable>``) run directly.

Each process gets a new session (process group) so that stopping it reaches
every child: ``ros2 run`` does not forward SIGTERM to its child, while SIGINT
to the group works.  :meth:`NodeProcess.stop` escalates SIGINT → SIGTERM →
SIGKILL for one process; :func:`stop_together` stops several at once, with
one deadline for all (a launch's nodes: every one gone within its bound,
not each in turn).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


class ExecutableNotFound(RuntimeError):
    """The package or its executable is not in the ament index."""


def find_executable(package: str, executable: str, env: Mapping[str, str] | None = None) -> Path:
    """``<prefix>/lib/<package>/<executable>`` for the first prefix that has it.

    Searches AMENT_PREFIX_PATH like ``ros2 run`` (via ament_index_python).
    """
    saved = os.environ.get("AMENT_PREFIX_PATH")
    if env is not None and "AMENT_PREFIX_PATH" in env:
        os.environ["AMENT_PREFIX_PATH"] = env["AMENT_PREFIX_PATH"]
    try:
        prefix = Path(get_package_prefix(package))
    except (OSError, PackageNotFoundError, KeyError) as error:
        raise ExecutableNotFound(
            f"package {package!r} is not in the ament index "
            f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH')!r}): {error}"
        ) from error
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    path = prefix / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ExecutableNotFound(f"no executable {executable!r} in {prefix / 'lib' / package}")
    return path


def node_command(
    package: str,
    executable: str,
    ros_args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
    use_ros2_cli: bool | None = None,
) -> list[str]:
    """The command line that starts one node, as ``ros2 run`` would."""
    search_path = (env or os.environ).get("PATH")
    ros2 = shutil.which("ros2", path=search_path)
    if use_ros2_cli is None:
        use_ros2_cli = ros2 is not None
    if use_ros2_cli:
        if ros2 is None:
            raise ExecutableNotFound("the ros2 command line is not on PATH")
        command = [ros2, "run", package, executable]
    else:
        command = [str(find_executable(package, executable, env))]
    if ros_args:
        command += ["--ros-args", *ros_args]
    return command


@dataclass
class NodeProcess:
    """One started node (or any command) in its own process group."""

    name: str
    command: list[str]
    log_path: Path
    process: subprocess.Popen[bytes]
    _log: IO[bytes] | None = field(default=None, repr=False)

    @classmethod
    def start(
        cls,
        name: str,
        command: Sequence[str],
        log_path: Path,
        env: Mapping[str, str] | None = None,
        cwd: Path | None = None,
        stdin_data: bytes | None = None,
    ) -> NodeProcess:
        """Start ``command``; ``stdin_data`` (e.g. the run's command key) is written into its
        standard input, a pipe closed after it (else the input is /dev/null)."""
        log_path.parent.mkdir(parents=True, exist_ok=True)
        log = log_path.open("ab")
        log.write(f"$ {' '.join(command)}\n".encode())
        log.flush()
        process = subprocess.Popen(
            list(command),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL if stdin_data is None else subprocess.PIPE,
            env=dict(env) if env is not None else None,
            cwd=cwd,
            start_new_session=True,
        )
        if process.stdin is not None:
            # A few bytes into an empty pipe: never blocks.  A child gone already reads nothing.
            try:
                process.stdin.write(stdin_data or b"")
                process.stdin.close()
            except BrokenPipeError:
                pass
        return cls(name, list(command), log_path, process, log)

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def is_running(self) -> bool:
        return self.process.poll() is None

    def signal_group(self, signum: int) -> None:
        try:
            os.killpg(self.process.pid, signum)
        except ProcessLookupError:
            pass

    def stop(self, timeout: float = 5.0) -> int:
        """Stop the whole process group: SIGINT, then SIGTERM, then SIGKILL."""
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.process.poll() is not None:
                break
            self.signal_group(signum)
            try:
                self.process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        return self.reap()

    def reap(self) -> int:
        """SIGKILL to the group — a leader still running, children that outlived it (same
        group) — then its exit status; the log is closed."""
        self.signal_group(signal.SIGKILL)
        code = self.process.wait()
        if self._log is not None:
            self._log.close()
            self._log = None
        return code

    def wait(self, timeout: float) -> int | None:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""


def stop_together(processes: Sequence[NodeProcess], deadline: float) -> dict[str, int]:
    """Stop every process group at once: SIGINT to each, then one wait for all until
    ``deadline`` (``time.monotonic()``), SIGKILL to whatever is left; exit statuses by name."""
    for process in processes:
        if process.is_running():
            process.signal_group(signal.SIGINT)
    for process in processes:
        process.wait(max(deadline - time.monotonic(), 0.0))
    return {process.name: process.reap() for process in processes}


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds pass."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval)
