"""tirebench_control: the bench's controllers and the offline closed loop (docs/model.md §5–§6).

ROS-free library modules (the node is :mod:`tirebench_control.controller_node`):

- :mod:`~tirebench_control.signals` — Measurement, ReferencePoint, ControlOutput.
- :mod:`~tirebench_control.controller` — the Controller protocol every law implements.
- :mod:`~tirebench_control.controller_registry` — the kinds a run can name, and what each can do.
- :mod:`~tirebench_control.slip_dynamics` — the bench in slip coordinates (c3, c7, ℓ).
- :mod:`~tirebench_control.backstepping` — the corrected backstepping law (and ``thesis_form``).
- :mod:`~tirebench_control.slip_reference` — s_d, or the k_ω roller-speed-feedback reference s_ref.
- :mod:`~tirebench_control.pi_baseline` — cascaded PI baseline with anti-windup.
- :mod:`~tirebench_control.gains` — validated gains and their one table (symbol, unit, range);
  :mod:`~tirebench_control.controller_factory` builds by name.
- :mod:`~tirebench_control.input_guard` — zero volts on non-finite, stale or out-of-order inputs.
- :mod:`~tirebench_control.law_setup` — the node's law, map and observer from its parameters.
- :mod:`~tirebench_control.reference_buffer` — the node's received references, one per state.
- :mod:`~tirebench_control.closed_loop` — ``run_closed_loop``, the one closed-loop function;
  :mod:`~tirebench_control.closed_loop_result` — its series, units and §6 metrics.
- :mod:`~tirebench_control.metrics` — §6 per-run figures (errors, settling, energy balance).
- :mod:`~tirebench_control.rate_estimates` — §5 closed-form decay rates.
- :mod:`~tirebench_control.map_fitting` — controller maps fitted to the plant's steady state.
- :mod:`~tirebench_control.map_access` — scalar access to a friction map.
- :mod:`~tirebench_control.comparison` — named, picklable experiments run in parallel.
- :mod:`~tirebench_control.thesis_comparison` — the thesis-comparison CLI (figures, tables).
"""
