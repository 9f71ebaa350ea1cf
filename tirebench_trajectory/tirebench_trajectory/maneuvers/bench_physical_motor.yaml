# Maneuver set "bench_physical_motor": the thesis maneuvers scaled to what the
# bench can do with K_f = K_m and a 24 V supply (docs/model.md §7). The back-EMF
# K_f*omega1 then dominates the voltage: the 8 m/s cruise would need ~70 V, the
# cruise speed is capped near 3.0 m/s (~2.4 m/s while accelerating at 1 m/s^2).
# These keep the same shapes at lower speed and acceleration; each is feasible
# (tightest margins, on the 1 ms grid: constant 17 %, ramp 8.7 %, sinusoid 13 %,
# braking ramp 17 %, slip steps 12 %, all voltage-limited).
# Format: see tirebench_trajectory/maneuver_presets.py.
maneuvers:
  constant:
    description: "constant roller surface speed 2.5 m/s (the thesis's 8 m/s needs ~70 V)"
    duration: 10.0
    speed: {type: constant, value: 2.5}

  ramp:
    description: "ramp 1.5 -> 2.5 m/s at 0.5 m/s^2 from t = 1 s"
    duration: 10.0
    speed: {type: ramp, start: 1.5, end: 2.5, acceleration: 0.5, start_time: 1.0, blend_time: 0.2}

  sinusoid:
    description: "positive sinusoid 2 + 0.5 sin(2 pi 0.2 t) m/s"
    duration: 10.0
    speed: {type: sinusoid, mean: 2.0, amplitude: 0.5, frequency: 0.2}

  braking_ramp:
    description: "braking ramp 2.5 -> 1.5 m/s at -0.5 m/s^2 from t = 1 s"
    duration: 10.0
    speed: {type: ramp, start: 2.5, end: 1.5, acceleration: -0.5, start_time: 1.0, blend_time: 0.2}

  slip_steps:
    description: >-
      slip-commanded test: slip-ratio steps 0 -> -0.01 -> +0.01 -> 0 from 2 m/s
      (any longer traction speeds the roller past the voltage limit)
    duration: 5.0
    initial_speed: 2.0
    slip_ratio:
      type: polyline
      times: [1.0, 1.2, 2.0, 2.2, 3.0, 3.2]
      values: [0.0, -0.01, -0.01, 0.01, 0.01, 0.0]
      blend_time: 0.2
