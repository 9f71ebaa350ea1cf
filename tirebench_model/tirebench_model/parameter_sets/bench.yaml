# Parameter set "bench" (the default): the thesis bench with its slips fixed, for
# reproducing the thesis's results (docs/model.md §7).
#
# Deviations from thesis_2008, each with its reason:
#   load_coefficient 0.09 (thesis 1.5): chosen so that the 8 m/s cruise needs the
#       current the thesis reports (i* ~ 0.752 A); with 1.5 the cruise needs
#       |mu_d| ~ 2.2 > mu_s and is infeasible.
#   motor_inertia 5.9e-5 (thesis 0): the rotor inertia of Table 5.3 is on the tire axis.
#   friction model lugre_distributed (thesis lugre_lumped): the lumped model's
#       steady-state map jumps at s = 0, so the slip inversion is degenerate; the
#       distributed model (with the transport term the thesis's (3.6) omits) has a
#       rising mu(lambda) branch.
#   viscous_friction +0.0018 (thesis -0.0018): sign slip fixed (cdw1999 preset).
#
# Kept as printed: back_emf_constant 1.4589e-4 V s/rad != torque_constant 0.92 N m/A,
# so the motor model is NOT energy-conserving (on this set at 8 m/s it delivers ~47 W
# of shaft power from ~5 W of electrical input); every report made with "bench" says so.
# See bench_physical_motor for K_f = K_m.
/**:
  ros__parameters:
    name: bench
    tire_radius: 0.12              # R1 [m]
    tire_inertia: 0.0072           # I1 [kg m^2]
    motor_inertia: 5.9e-5          # J_m [kg m^2] Table 5.3
    roller_radius: 0.36            # R2 [m]
    roller_inertia: 0.389          # I2 [kg m^2]
    normal_load: 42.92             # F_n [N]
    load_coefficient: 0.09         # C_ax [N s^2/m^2] (thesis 1.5, see above)
    tire_viscous_friction: 0.0     # B [N m s/rad]
    roller_viscous_friction: 0.0   # B2 [N m s/rad]
    armature_resistance: 9.57      # R [ohm]
    armature_inductance: 0.0201    # L [H]
    torque_constant: 0.92          # K_m [N m/A]
    back_emf_constant: 1.4589e-4   # K_f [V s/rad], as printed: motor not conservative
    supply_voltage: 24.0           # V_s [V]
    current_limit: 2.5             # i_max [A]
    slip_ratio_limit: 0.95         # lambda_max
    tire_mass: 1.0                 # m1 [kg], reference only
    roller_mass: 6.0               # m2 [kg], reference only
    quarter_vehicle_mass: 17.5     # m_eq [kg], reference only
    gravity: 9.81                  # g [m/s^2], reference only
    friction:
      preset: cdw1999              # Table 3.1 with sigma2 = +0.0018, L_c = 0.25 m
      model: lugre_distributed
      cell_count: 50
      load_distribution: uniform
