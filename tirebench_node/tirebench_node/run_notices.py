"""What a node refused or changed during its run, for its diagnostics and the verdict (no ROS).

Nothing on the graph changes a run unseen.  A node keeps, per run:

- the requests it refused while a maneuver ran (a ``start``, ``reset`` or
  controller reset from anyone, a parameter change that would loosen a
  safety value): ``step K: REQUEST refused: REASON``;
- the parameter changes it accepted and applied: ``step K: NODE NAME OLD -> NEW``.

Both go out with the node's ``/diagnostics`` status (:meth:`RunNotices.values`:
``refused_requests`` / ``refused_request_log``, ``parameter_changes`` /
``parameter_change_log``, one entry per line), published at once when one is
added, so the launcher's verdict counts every refusal as a notice and lists
every change (``tirebench_bringup.run_monitor``).  A new run (an accepted
reset or start) begins a new list.  A maneuver runs, for each node, from the
start of a run with a known last step until the bench has passed that step
(or fell silent for :data:`MANEUVER_STALE` s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: The /diagnostics keys a node reports its notices under (the launcher reads them).
REFUSED_REQUESTS, REFUSED_REQUEST_LOG = "refused_requests", "refused_request_log"
PARAMETER_CHANGES, PARAMETER_CHANGE_LOG = "parameter_changes", "parameter_change_log"
#: The most entries of each kind a status carries (the count is always complete).
MAX_LOGGED = 50
#: A maneuver whose bench has been silent this long no longer runs (its plant is gone) [s]: a
#: node started by hand takes the next run's start or reset then.
MANEUVER_STALE = 5.0


def step_text(step: int | None) -> str:
    return "step ?" if step is None else f"step {step}"


@dataclass
class RunNotices:
    """The refusals and accepted changes of a node's run (module docstring)."""

    refused: list[str] = field(default_factory=list)
    changes: list[str] = field(default_factory=list)
    refused_count: int = 0
    change_count: int = 0

    def refuse(self, step: int | None, request: str, reason: str) -> str:
        """Note a refused request; its line (the node logs it and answers with the reason)."""
        line = f"{step_text(step)}: {request} refused: {' '.join(reason.split())}"
        self.refused_count += 1
        if len(self.refused) < MAX_LOGGED:
            self.refused.append(line)
        return line

    def changed(self, step: int | None, node: str, name: str, old: object, new: object) -> str:
        """Note an accepted change applied from ``step``; its line."""
        line = f"{step_text(step)}: {node} {name} {old!r} -> {new!r}"
        self.change_count += 1
        if len(self.changes) < MAX_LOGGED:
            self.changes.append(line)
        return line

    def clear(self) -> None:
        """A new run begins."""
        self.refused.clear()
        self.changes.clear()
        self.refused_count = self.change_count = 0

    def values(self) -> dict[str, str]:
        """For the node's ``/diagnostics`` status."""
        return {
            REFUSED_REQUESTS: str(self.refused_count),
            REFUSED_REQUEST_LOG: "\n".join(self.refused),
            PARAMETER_CHANGES: str(self.change_count),
            PARAMETER_CHANGE_LOG: "\n".join(self.changes),
        }
