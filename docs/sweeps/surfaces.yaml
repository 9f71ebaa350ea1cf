# Example sweep (README, "Sweeps"): the thesis ramp on dry and wet asphalt,
# backstepping over three slip gains and the cascaded PI baseline.
#   tirebench sweep docs/sweeps/surfaces.yaml --out runs/sweep-surfaces
name: ramp on dry and wet asphalt
description: >-
  Backstepping (slip gain f = 20, 50, 80 1/s) and the cascaded PI on the
  `bench` ramp (4 -> 8 m/s), the plant and the controller's map on the same
  Burckhardt surface.
metrics: [slip_velocity_error_rms, roller_speed_error_rms, peak_current, time_saturated]
fixed:
  maneuver: ramp
  parameter_set: bench
grid:
  plant_friction: [burckhardt_dry_asphalt, burckhardt_wet_asphalt]
  controller: [backstepping, pi]
  gains.slip_gain: [20, 50, 80]
