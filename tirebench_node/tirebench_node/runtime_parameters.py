"""The parameters every tirebench node has from its runtime: the lifeline and the real-time options.

:func:`tirebench_node.node_runtime.run_node` declares them once the node is
built (:class:`~tirebench_node.node_runtime.Lifeline`,
:func:`~tirebench_node.node_runtime.realtime_options`); a node's own start-up
check (:func:`tirebench_node.node_parameters.check_overrides_used`) runs
before that and counts them as known.  Each is a :class:`NodeParameter`
whose description carries its unit.

``lifeline_pid`` is the launcher's process for a node on its host
(:mod:`tirebench_node.lifeline_watch`): such a node stops as soon as that process
ends, and judges the heartbeat's silence with ``WATCHED_TIMEOUT`` instead.
"""

from __future__ import annotations

from tirebench_node.parameter_spec import NodeParameter
from tirebench_node.realtime import DEFAULT_BUSY_WAIT
from tirebench_params.ranges import Range

#: Stop when the launcher's heartbeat is missing this long [s]: 7 heartbeats of 0.1 s missed;
#: with the stop (≈ 0.5 s measured) within 2 s.
DEFAULT_LIFELINE_TIMEOUT = 0.75

LIFELINE = NodeParameter(
    "lifeline",
    "",
    "run id of the launcher whose heartbeat this node watches; '' = none (started by hand)",
)
LIFELINE_TIMEOUT = NodeParameter(
    "lifeline_timeout",
    DEFAULT_LIFELINE_TIMEOUT,
    "stop when the launcher's heartbeat is missing this long [s]",
)
#: Linux's largest pid (PID_MAX_LIMIT, 2^22).
MAX_PID = 4_194_304
LIFELINE_PID = NodeParameter(
    "lifeline_pid",
    0,
    "pid of the launcher on this host, an ancestor of this node's process: the node stops when "
    "it ends; 0 = none (another host, or started by hand)",
    Range("pid", "", low=0, high=MAX_PID, integer=True),
)
RT_POLICY = NodeParameter("rt_policy", "", "scheduling: '' (as started) | other | fifo | rr")
RT_PRIORITY = NodeParameter("rt_priority", 0, "priority with fifo/rr: 1-99 (0 for other)")
RT_CPUS = NodeParameter("rt_cpus", "", "cores to run on, e.g. 1, 0+2, 2-3 ('' = as started)")
RT_MLOCK = NodeParameter("rt_mlock", False, "lock current and future memory (mlockall)")
RT_GC = NodeParameter("rt_gc", "default", "garbage collector: default | manual")
RT_BUSY_WAIT = NodeParameter(
    "rt_busy_wait",
    DEFAULT_BUSY_WAIT,
    "tick timer: spin this long before a deadline [s], 0-200e-6",
)

LIFELINE_PARAMETERS = (LIFELINE.name, LIFELINE_TIMEOUT.name, LIFELINE_PID.name)
REALTIME_PARAMETERS = tuple(
    spec.name for spec in (RT_POLICY, RT_PRIORITY, RT_CPUS, RT_MLOCK, RT_GC, RT_BUSY_WAIT)
)
#: What :func:`~tirebench_node.node_runtime.run_node` declares on every node once it is built.
RUNTIME_PARAMETERS = LIFELINE_PARAMETERS + REALTIME_PARAMETERS
