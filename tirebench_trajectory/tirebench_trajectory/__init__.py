"""tirebench_trajectory: references for the bench by model inversion (docs/model.md §4).

ROS-free library (the node, :mod:`.trajectory_node`, is the only rclpy user):

=========================  ===================================================
module                     what it is
=========================  ===================================================
``profiles``               C³ time profiles with analytic derivatives to 3rd
                           order: constant, blended ramp/polyline, sinusoid,
                           quintic smoothing spline through CSV samples
``smoothstep``             the degree-7 smoothstep of the corner blends
``reference_samples``      ``ReferenceSamples``: the ``Reference`` message's
                           fields as arrays
``reference_trajectory``   the generator interface; the step grid t_k = k·T
``inverse_model``          speed-commanded maneuvers: v_d → ω2d, μ_d, s_d,
                           ω1d, i_ad, V_ed (re-exports ``ReferenceSamples``)
``stable_branch``          s_d: root of μ̂_ss = μ_d on the stable branch
``friction_peaks``         peaks of the map along a maneuver (table + exact)
``slip_commanded``         λ_d(t) / s_d(t) maneuvers run forward
``feasibility``            the feasibility report and ``require_feasible``
``initial_state``          the start of a run: steady, cold, speed offset
``maneuver_presets``       maneuver files (``maneuvers/*.yaml``) and loading
``check_cli``              ``tirebench check``
``errors``                 the error types
=========================  ===================================================
"""
