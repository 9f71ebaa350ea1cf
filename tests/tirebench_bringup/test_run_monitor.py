"""The launcher's run monitor: what it reads from the nodes' diagnostics into the verdict."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from tirebench_bringup.run_monitor import RunMonitor
from tirebench_bringup.verdict import judge


def status(name: str, **values: str) -> DiagnosticStatus:
    return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v) for k, v in values.items()])


def test_a_real_time_demotion_of_any_node_is_an_invalidating_event(graph) -> None:
    """RLIMIT_RTTIME soft limit (tirebench_node.realtime): the node's diagnostics count it."""
    monitor = RunMonitor(graph.node)
    try:
        monitor.begin(last_step=99)
        monitor._on_diagnostics(
            DiagnosticArray(
                status=[
                    status("tirebench: plant", mode="hardware", rt_demotions="1"),
                    status("tirebench: controller", rt_demotions="0"),
                    status("tirebench: trajectory"),
                ]
            )
        )
        events = [e for e in monitor.diagnostic_events() if e.cause == "realtime_demoted"]
        assert [(e.count, e.detail) for e in events] == [
            (1, "tirebench: plant (from its diagnostics)")
        ]
        judged = judge(monitor.events(), 100)
        assert not judged.valid and "realtime_demoted" in judged.invalidating
    finally:
        monitor.close()
