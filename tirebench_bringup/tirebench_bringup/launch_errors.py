"""How a launch ends: the exit statuses of ``tirebench launch`` and the errors that carry them.

When each status is given: :mod:`tirebench_bringup.launcher` (its docstring, "Exit status").
"""

from __future__ import annotations

from tirebench_bringup.verdict import RunEvent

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
