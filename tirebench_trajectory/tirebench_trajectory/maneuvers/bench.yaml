# Maneuver set "bench": the thesis's Chapter 5 maneuvers (docs/model.md §4) plus the
# braking ramp and two slip-commanded tests. Used by parameter sets without a
# maneuver set of their own (thesis_2008 runs these and is reported infeasible).
#
# The thesis gives no ramp or sinusoid numbers; these are docs/model.md §4's
# defaults. 10 s each. Speeds are roller surface speeds v_d [m/s].
# Format: see tirebench_trajectory/maneuver_presets.py.
maneuvers:
  constant:
    description: "thesis ch. 5: constant roller surface speed 8 m/s"
    duration: 10.0
    speed: {type: constant, value: 8.0}

  ramp:
    description: "thesis ch. 5 ramp (docs/model.md default): 4 -> 8 m/s at 1 m/s^2 from t = 1 s"
    duration: 10.0
    speed: {type: ramp, start: 4.0, end: 8.0, acceleration: 1.0, start_time: 1.0, blend_time: 0.2}

  sinusoid:
    description: "thesis ch. 5 positive sinusoid (docs/model.md default): 6 + 2 sin(2 pi 0.2 t) m/s"
    duration: 10.0
    speed: {type: sinusoid, mean: 6.0, amplitude: 2.0, frequency: 0.2}

  braking_ramp:
    description: "not in the thesis: braking ramp 8 -> 4 m/s at -1 m/s^2 from t = 1 s"
    duration: 10.0
    speed: {type: ramp, start: 8.0, end: 4.0, acceleration: -1.0, start_time: 1.0, blend_time: 0.2}

  slip_sweep:
    description: >-
      slip-commanded test: traction slip ratio swept slowly 0 -> -0.12 over 20 s
      from 8 m/s, held 1 s, released to 0; traces the quasi-static mu-lambda curve
      (the roller speeds up to ~13.4 m/s, where the load balances the friction)
    duration: 25.0
    initial_speed: 8.0
    slip_ratio: {type: polyline, times: [1.0, 21.0, 22.0, 24.0], values: [0.0, -0.12, -0.12, 0.0], blend_time: 0.5}

  slip_steps:
    description: >-
      slip-commanded test: slip-ratio steps (0.2 s smoothstep transitions)
      0 -> -0.04 -> -0.08 -> -0.04 -> +0.03 (braking) -> 0 from 8 m/s;
      exposes the friction transient
    duration: 10.0
    initial_speed: 8.0
    slip_ratio:
      type: polyline
      times: [1.0, 1.2, 3.0, 3.2, 5.0, 5.2, 7.0, 7.2, 8.0, 8.2]
      values: [0.0, -0.04, -0.04, -0.08, -0.08, -0.04, -0.04, 0.03, 0.03, 0.0]
      blend_time: 0.2
