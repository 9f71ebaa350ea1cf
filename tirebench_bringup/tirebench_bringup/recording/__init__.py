"""The recorder's parts; :mod:`tirebench_bringup.recorder_node` is the node that runs them.

- :mod:`.settings` — its ROS parameters (:class:`~.settings.RecorderSettings`),
  declared and checked; :mod:`.command_line` — ``tirebench record``'s options.
- :mod:`.recorder` — :class:`~.recorder.Recorder`, the logic on a node: discovery,
  subscriptions, what each message does, when the recording is done.
- :mod:`.session` — the bag: opened with the run record, written, finished.
- :mod:`.topic` — one recorded topic (its readers, its subscription's QoS);
  :mod:`.stamps` — a message's own time, read from its bytes.
- :mod:`.run_verdict` — the verdict the bag keeps; :mod:`.parameter_changes` —
  the runtime parameter changes, placed on the step grid; :mod:`.graph_parameters`
  — the controller's gains and the nodes' configuration, from their parameter
  services.
"""
