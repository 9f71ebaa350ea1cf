# Parameter set "thesis_2008": the bench of the 2008 UNAM thesis (J. G. Aguilar
# Martinez) exactly as printed, with only the unit fixes of docs/model.md §1/§3.
# Its inconsistencies are kept on purpose; the consistency report lists them:
#   - load_coefficient 1.5 N s^2/m^2 (Table 5.1): the 8 m/s cruise then needs
#     |mu_d| = C_ax v^2/F_n ~ 2.2 > mu_s, so the thesis's own maneuvers are infeasible.
#   - friction model lugre_lumped (3.9)-(3.11): its steady-state map jumps at s = 0,
#     so the slip inversion of §4 is degenerate.
#   - viscous_friction (sigma2) = -0.0018 s/m (Table 3.1): a sign slip (loads with a warning).
#   - back_emf_constant 1.4589e-4 V s/rad != torque_constant 0.92 N m/A (Table 5.2):
#     the motor model is not energy-conserving.
#   - motor_inertia 0: the thesis's simulations ignore the rotor inertia.
# Unit fixes: tire_inertia printed in "N/m" (4.68); roller_inertia 0.389 from Table 4.1
# ((4.69) prints 0.4539 from a mistyped radius); sigma1 printed "49487x10^-4";
# stribeck_velocity printed in "[s/m]".
/**:
  ros__parameters:
    name: thesis_2008
    tire_radius: 0.12              # R1 [m] (4.63)
    tire_inertia: 0.0072           # I1 = m1 R1^2 / 2 [kg m^2] (4.68)
    motor_inertia: 0.0             # J_m [kg m^2]: ignored by the thesis's simulations
    roller_radius: 0.36            # R2 [m] (4.64)
    roller_inertia: 0.389          # I2 [kg m^2] Table 4.1
    normal_load: 42.92             # F_n = m_eq g / 4 [N] (2.3)
    load_coefficient: 1.5          # C_ax [N s^2/m^2] Table 5.1
    tire_viscous_friction: 0.0     # B [N m s/rad]: not given (4.3)
    roller_viscous_friction: 0.0   # B2 [N m s/rad]: extension, not in the thesis
    armature_resistance: 9.57      # R [ohm] Table 5.2
    armature_inductance: 0.0201    # L [H] Table 5.2
    torque_constant: 0.92          # K_m [N m/A] Table 5.2
    back_emf_constant: 1.4589e-4   # K_f [V s/rad] Table 5.2 (as printed)
    supply_voltage: 24.0           # V_s [V] Table 5.2
    current_limit: 2.5             # i_max [A] ~ V_s/R (docs/model.md §4)
    slip_ratio_limit: 0.95         # lambda_max (docs/model.md §4)
    tire_mass: 1.0                 # m1 [kg] (4.65), reference only
    roller_mass: 6.0               # m2 [kg] (4.66), reference only
    quarter_vehicle_mass: 17.5     # m_eq [kg] (4.62), reference only
    gravity: 9.81                  # g [m/s^2] Table 5.1, reference only
    friction:
      preset: cdw1999              # Table 3.1 values
      model: lugre_lumped          # the thesis's model (3.9)-(3.11)
      viscous_friction: -0.0018    # sigma2 as printed in Table 3.1 (sign slip, warns)
