# Friction preset "cdw2003": a dry-road LuGre parameter set (docs/model.md §7).
# sigma0 = 181.54 1/m and sigma1 = 1 s/m as found in public code; UNVERIFIED
# against the Canudas de Wit et al. 2003 paper. The distributed steady-state map
# peaks near mu = 1.1 at |lambda| ~ 0.25 (traction) / 0.31 (braking) at 8 m/s.
model: lugre_distributed
bristle_stiffness: 181.54        # sigma0 [1/m]
bristle_damping: 1.0             # sigma1 [s/m]
viscous_friction: 0.0018         # sigma2 [s/m]
coulomb_friction: 0.8            # mu_c [-]
static_friction: 1.55            # mu_s [-]
stribeck_velocity: 6.57          # v_s [m/s]
stribeck_exponent: 0.5           # alpha [-]
patch_length: 0.25               # L_c [m]
rolling_coefficient: 4.666666666666667   # kappa = 7/(6 L_c) [1/m]
cell_count: 50
load_distribution: uniform
trapezoid_ramp_fraction: 0.25
