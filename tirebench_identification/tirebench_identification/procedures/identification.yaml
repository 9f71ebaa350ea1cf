# Identification procedures: slip-commanded maneuvers for the friction fits
# (issue 9). Maneuver-set format of tirebench_trajectory (maneuver_presets.py):
# run any of them on the bench with the trajectory node's
#   -p maneuver_set:=<this file> -p maneuver:=<name>
# and the backstepping controller, recording the run (tirebench launch --record
# / tirebench record).
#
# Every procedure commands the slip ratio lambda_d(t) and lets the roller respond
# (docs/model.md §4, slip-commanded maneuvers): a slip-commanded bench cannot hold the
# speed, so "at several speeds" means "starting from several speeds". What limits
# them on the `bench` set: the current limit i_max = 2.5 A caps |mu| near
# K_m*i_max/(F_n*R1) = 0.45 (so |lambda| <= 0.09 in traction with cdw1999
# friction); in traction the roller runs up towards the speed where the load
# balances the friction, in braking it slows quickly (the roller is light and its
# load C_ax*v^2 large), which keeps braking sweeps short.
#
# Needs from the bench, every procedure: tire pressed on the roller at the normal
# load of the parameter set; slip controller running (backstepping); both encoders;
# mu measured (torque sensor) or estimated from the roller (then the roller's
# calibration, I2, C_ax, B2, must be known: run the calibration procedures first).
# Durations are the maneuver's own; add ~2 s of set-up (reset, spin to the start
# speed) per run.
maneuvers:
  sweep_traction_from_4:
    description: >-
      quasi-static mu-lambda, traction: lambda 0 -> -0.09 -> 0, 4 s each way
      (|d lambda/dt| = 0.0225 1/s), starting at 4 m/s; the roller speeds up to
      ~12 m/s. Needs: slip control, mu measurement. Runs 9 s.
    duration: 9.0
    initial_speed: 4.0
    slip_ratio: {type: polyline, times: [0.5, 4.5, 8.5], values: [0.0, -0.09, 0.0], blend_time: 0.4}

  sweep_traction_from_8:
    description: >-
      quasi-static mu-lambda, traction: lambda 0 -> -0.09 -> 0, 4 s each way,
      starting at 8 m/s (the roller runs up to ~13 m/s). Needs: slip control,
      mu measurement. Runs 9 s.
    duration: 9.0
    initial_speed: 8.0
    slip_ratio: {type: polyline, times: [0.5, 4.5, 8.5], values: [0.0, -0.09, 0.0], blend_time: 0.4}

  stribeck_run_ups_from_2:
    description: >-
      the Stribeck curve g(s) (issue 20): three run-ups at the largest traction
      slip ratio the current limit allows with margin (lambda = -0.10, ~2.4 A of
      2.5 A on the simulated bench), each followed by a braking hold at
      lambda = +0.06 that slows the roller again. At a held slip ratio the
      bristles' stress sigma0*L_c*|s|/(R1*|omega1|) stays near its largest
      reachable value (where mu_ss depends on g(s), not only on sigma0) while
      the roller runs up from ~2-3 to ~12 m/s, so |s| sweeps 0.2 -> 1.2 m/s in
      traction (~4 s each) and 0.4 -> 0.1 m/s in braking: the widest span of
      exp(-|s/v_s|^alpha) this bench can reach (|s| ~ v_s = 12.5 m/s would need
      |mu| ~ 0.6-0.7, beyond i_max). The roller's speed changes at <= 7 m/s^2,
      slow against the contact's relaxation (R1*|omega1|/L_c >~ 8 1/s), so the
      friction stays near its steady state. Needs: slip control, mu measurement;
      the bench spun to 2 m/s first. Runs 19 s.
    duration: 19.0
    initial_speed: 2.0
    slip_ratio:
      type: polyline
      times: [0.3, 1.0, 4.5, 5.0, 6.5, 7.0, 7.5, 11.0, 11.5, 13.0, 13.5, 14.0, 17.5, 18.5]
      values: [0.0, -0.10, -0.10, 0.06, 0.06, 0.0, -0.10, -0.10, 0.06, 0.06, 0.0, -0.10, -0.10, 0.0]
      blend_time: 0.2

  slip_plateaus_from_8:
    description: >-
      quasi-static mu-lambda, braking and traction: slip-ratio plateaus that
      alternate between braking and traction, +0.01, -0.03, +0.02, -0.05, +0.03,
      -0.07, +0.04, -0.08 (0.1 s transitions, 1.1 s holds), starting at 8 m/s; the
      traction plateaus make up for the braking so the roller stays between ~3 and
      8 m/s (on `bench` the light roller and its load C_ax*v^2 make a slow braking
      sweep impossible: at 12 m/s the load alone decelerates it at ~4 m/s^2). The
      slip controller settles a plateau at ~7 1/s (docs/model.md §5), so the last
      ~0.4 s of each hold is steady. Needs: slip control, mu measurement.
      Runs 10.2 s.
    duration: 10.2
    initial_speed: 8.0
    slip_ratio:
      type: polyline
      times: [0.2, 0.3, 1.4, 1.5, 2.6, 2.7, 3.8, 3.9, 5.0, 5.1, 6.2, 6.3, 7.4, 7.5, 8.6, 8.7, 9.8, 9.9]
      values: [0.0, 0.01, 0.01, -0.03, -0.03, 0.02, 0.02, -0.05, -0.05, 0.03, 0.03, -0.07, -0.07, 0.04, 0.04,
               -0.08, -0.08, 0.0]
      blend_time: 0.1

  slip_oscillation_from_8:
    description: >-
      friction hysteresis: the slip ratio as a triangle wave between -0.09 and
      +0.04 (|d lambda/dt| = 0.065 1/s), two periods of 4 s, starting at 8 m/s;
      the traction phases make up for the braking and the load, so the roller
      stays between ~4.3 and ~8.4 m/s. Too fast to be quasi-static (the rising and
      falling branches differ by up to ~0.05 in mu with cdw1999 friction): data
      for dynamic fits. Needs: slip control, mu measurement. Runs 10.2 s.
    duration: 10.2
    initial_speed: 8.0
    slip_ratio:
      type: polyline
      times: [0.5, 1.115, 3.115, 5.115, 7.115, 9.115, 9.731]
      values: [0.0, 0.04, -0.09, 0.04, -0.09, 0.04, 0.0]
      blend_time: 0.3

  slip_steps_and_reversals:
    description: >-
      friction transient: slip-ratio steps with 0.1 s smoothstep transitions
      0 -> -0.04 -> -0.07 -> -0.02 -> +0.02 (reversal to braking) -> -0.04
      (reversal to traction), 0.6 s apart, from 8 m/s. The slip controller's
      own response (docs/model.md §5: ~7 1/s with a dynamic friction) shapes the
      recorded slip; the fit uses the recorded slip, not the command.
      Needs: slip control, mu measurement. Runs 3.6 s.
    duration: 3.6
    initial_speed: 8.0
    slip_ratio:
      type: polyline
      times: [0.3, 0.4, 0.9, 1.0, 1.5, 1.6, 2.1, 2.2, 2.7, 2.8]
      values: [0.0, -0.04, -0.04, -0.07, -0.07, -0.02, -0.02, 0.02, 0.02, -0.04]
      blend_time: 0.1
