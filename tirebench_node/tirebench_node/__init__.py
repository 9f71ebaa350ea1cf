"""tirebench_node: the ROS node layer every tirebench node runs on.

- :mod:`tirebench_node.node_runtime`: the life of a node process (stop signal,
  hand-taken messages, lifeline, flush on exit);
- :mod:`tirebench_node.topics`: topic and service names with their QoS
  (:mod:`tirebench_node.topic_names` holds the names alone, importable
  without rclpy, for the bag tools);
- :mod:`tirebench_node.node_parameters`: declaration, validation and runtime
  change of a node's ROS parameters (:mod:`tirebench_node.parameter_spec`: one
  parameter's default, meaning and allowed values;
  :mod:`tirebench_node.runtime_parameters`: the lifeline and real-time ones
  every node has);
- :mod:`tirebench_node.realtime`: the OS real-time options (scheduling, CPUs,
  memory lock, garbage collection), without ROS;
- :mod:`tirebench_node.diagnostics`: a node's ``/diagnostics`` status;
- :mod:`tirebench_node.run_notices`: what a node refused or changed during its
  run (in that status, for the verdict), without ROS;
- :mod:`tirebench_node.matched_publishers`: the ``N publisher(s) matched`` readiness lines.

The physics, trajectory and control libraries stay ROS-free; only the nodes
import this package.  The package ``__init__`` imports nothing, so that
``tirebench_node.topic_names`` stays ROS-free.
"""
