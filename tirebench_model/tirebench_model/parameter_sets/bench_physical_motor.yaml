# Parameter set "bench_physical_motor": "bench" with K_f = K_m, the SI identity of a
# DC motor (docs/model.md §7), so the motor model conserves energy.
#
# Deviations from thesis_2008: those of "bench" (load_coefficient 0.09, motor_inertia
# 5.9e-5, lugre_distributed friction, sigma2 = +0.0018), plus
#   back_emf_constant 0.92 V s/rad (thesis 1.4589e-4): equal to the torque constant.
# Consequence (a design finding about the bench): the 8 m/s cruise needs ~70 V,
# far above the 24 V supply; the cruise speed is capped near 3.0 m/s (~2.4 m/s while
# accelerating at 1 m/s^2). The consistency report computes these limits.
/**:
  ros__parameters:
    name: bench_physical_motor
    tire_radius: 0.12              # R1 [m]
    tire_inertia: 0.0072           # I1 [kg m^2]
    motor_inertia: 5.9e-5          # J_m [kg m^2]
    roller_radius: 0.36            # R2 [m]
    roller_inertia: 0.389          # I2 [kg m^2]
    normal_load: 42.92             # F_n [N]
    load_coefficient: 0.09         # C_ax [N s^2/m^2]
    tire_viscous_friction: 0.0     # B [N m s/rad]
    roller_viscous_friction: 0.0   # B2 [N m s/rad]
    armature_resistance: 9.57      # R [ohm]
    armature_inductance: 0.0201    # L [H]
    torque_constant: 0.92          # K_m [N m/A]
    back_emf_constant: 0.92        # K_f [V s/rad] = K_m (thesis 1.4589e-4)
    supply_voltage: 24.0           # V_s [V]
    current_limit: 2.5             # i_max [A]
    slip_ratio_limit: 0.95         # lambda_max
    tire_mass: 1.0                 # m1 [kg], reference only
    roller_mass: 6.0               # m2 [kg], reference only
    quarter_vehicle_mass: 17.5     # m_eq [kg], reference only
    gravity: 9.81                  # g [m/s^2], reference only
    friction:
      preset: cdw1999
      model: lugre_distributed
      cell_count: 50
      load_distribution: uniform
