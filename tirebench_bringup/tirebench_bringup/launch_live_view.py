"""The launcher's side of the live view (``--live``): where it serves, a viewer, its summary.

The live view node (:mod:`tirebench_bringup.live_view_node`) says in its log
where it serves (:data:`SERVING_LINE`), when a viewer subscribes, and what it
sent (:data:`SUMMARY_LINE`); the launcher reads those lines off the log.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from tirebench_bringup.launch_config import LIVE_VIEW
from tirebench_bringup.launch_errors import EXIT_NODE_FAILED, LaunchError
from tirebench_bringup.live_view_node import SERVING_LINE, SUMMARY_LINE
from tirebench_bringup.node_process import NodeProcess


def layout_path() -> str:
    """The installed Foxglove layout of the live view (README, "Watching a run live")."""
    try:
        return str(
            Path(get_package_share_directory("tirebench_bringup"))
            / "layouts"
            / "tirebench_live.json"
        )
    except LookupError:  # PackageNotFoundError is a KeyError
        return "share/tirebench_bringup/layouts/tirebench_live.json"


def log_line(text: str, marker: str) -> str | None:
    """The last line of a node's log that contains ``marker``."""
    found = [line for line in text.splitlines() if marker in line]
    return found[-1] if found else None


def announce_live_view(
    process: NodeProcess,
    wait: float,
    check: Callable[[], None],
    pause: Callable[[float], None],
    say: Callable[[str], None],
    timeout: float = 15.0,
) -> None:
    """Say where the live view serves; with ``wait`` > 0 (``--live-wait``), wait up to ``wait``
    seconds for a viewer to subscribe.

    Args:
        process: the live view node's process (its log says where it serves).
        check: raises :class:`LaunchError` when a node has exited (called while waiting).
        pause: lets ``seconds`` pass while waiting for a viewer (spinning the graph).
        say: the launcher's output.
    """
    deadline = time.monotonic() + timeout
    while (line := log_line(process.log_text(), SERVING_LINE)) is None:
        check()
        if time.monotonic() > deadline:
            raise LaunchError(
                f"live view did not start serving within {timeout:g} s (see {process.log_path})",
                EXIT_NODE_FAILED,
                node=LIVE_VIEW.name,
            )
        time.sleep(0.05)
    url = line.split(SERVING_LINE, 1)[1].split()[0]
    say(
        f"live view: {url} (Foxglove: Open connection -> Foxglove WebSocket -> {url}; "
        f"layout {layout_path()})"
    )
    if wait <= 0:
        return
    say(f"waiting up to {wait:g} s for a viewer to subscribe")
    deadline = time.monotonic() + wait
    while " subscribed to " not in process.log_text():
        check()
        if time.monotonic() > deadline:
            say(f"no viewer subscribed within {wait:g} s: starting anyway")
            return
        pause(0.1)
    say("a viewer subscribed: starting")


def live_view_summary(process: NodeProcess) -> str:
    """What the live view sent, from its summary line (after it stopped)."""
    summary = log_line(process.log_text(), SUMMARY_LINE)
    return (
        summary.split(SUMMARY_LINE, 1)[1].strip()
        if summary
        else "n/a (the live view wrote no summary; see its log)"
    )
