# Friction preset "cdw1999": the LuGre values of the thesis, Table 3.1
# (Canudas de Wit & Tsiotras 1999), with the sign of sigma2 fixed (docs/model.md §3, §7).
#
# Deviations from the thesis as printed:
#   viscous_friction  +0.0018 s/m, thesis -0.0018: with the spec's sign convention
#                     sigma2 keeps its sign (viscous friction grows with |s|);
#                     the thesis's minus is a slip, kept only in thesis_2008.
#   bristle_damping   4.9487 s/m: the thesis prints "49487x10^-4".
#   stribeck_velocity 12.5 m/s: the thesis prints the unit "[s/m]".
#   patch_length      0.25 m: not in the thesis (its model (3.6) has no patch);
#                     docs/model.md §3/§7 value for the distributed model.
#   rolling_coefficient = 7/(6*L_c): the usual lumped-rolling constant (docs/model.md §3).
model: lugre_distributed
bristle_stiffness: 40.0          # sigma0 [1/m]
bristle_damping: 4.9487          # sigma1 [s/m]
viscous_friction: 0.0018         # sigma2 [s/m]
coulomb_friction: 0.5            # mu_c [-]
static_friction: 0.9             # mu_s [-]
stribeck_velocity: 12.5          # v_s [m/s]
stribeck_exponent: 0.5           # alpha [-]
patch_length: 0.25               # L_c [m]
rolling_coefficient: 4.666666666666667   # kappa = 7/(6 L_c) [1/m]
cell_count: 50                   # N, contact patch cells
load_distribution: uniform       # w(zeta) = 1/L_c
trapezoid_ramp_fraction: 0.25    # used only with load_distribution: trapezoidal
