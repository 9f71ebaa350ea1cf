# One sample of the reference trajectory (docs/model.md §4) for plant step `step`,
# computed by inverting the model from the desired roller surface speed v_d(t).

std_msgs/Header header                  # stamp = bench time the sample is for
uint64 step                             # the plant step this reference belongs to
uint64 run_id                           # the run (StartManeuver.run_id); 0 = no run

float64 roller_surface_speed            # v_d [m/s]
float64 roller_surface_acceleration     # dv_d/dt [m/s^2]
float64 roller_surface_jerk             # d2v_d/dt2 [m/s^3]
float64 roller_surface_snap             # d3v_d/dt3 [m/s^4]
float64 roller_speed                    # omega2d = v_d/R2 [rad/s]
float64 roller_acceleration             # d omega2d/dt [rad/s^2]
float64 friction_coefficient            # mu_d [-]
float64 friction_coefficient_rate       # d mu_d/dt [1/s]
float64 slip_velocity                   # s_d [m/s]
float64 slip_velocity_rate              # d s_d/dt [m/s^2]
float64 slip_velocity_acceleration      # d2 s_d/dt2 [m/s^3]
float64 tire_speed                      # omega1d [rad/s]
float64 tire_acceleration               # d omega1d/dt [rad/s^2]
float64 current                         # i_ad, feedforward armature current [A]
float64 current_rate                    # d i_ad/dt [A/s]
float64 voltage                         # V_ed, feedforward armature voltage [V]

bool feasible                           # the whole maneuver passed the feasibility check
float64 tightest_margin                 # smallest relative margin of the check over the maneuver [-] (< 0: violated)
bool done                               # true on the last sample of the maneuver
