# Internal signals of the controller for one plant step (docs/model.md §5).
# The controller's type and gains are ROS parameters (and bag metadata), not fields.

std_msgs/Header header                  # stamp = bench time of the PlantState the controller answered
uint64 step                             # that PlantState's step
uint64 run_id                           # that PlantState's run_id

float64 roller_speed_error              # omega2 - omega2d [rad/s]
float64 slip_velocity_error             # s - s_d [m/s]
float64 virtual_current                 # i*, virtual control [A]
float64 current_error                   # z = i - i* [A]
float64 lyapunov                        # W = gamma2*s_err^2/2 + z^2/2 [A^2]
float64 estimated_friction_coefficient  # mu_hat the law used: the friction map's, or the observer's (docs/model.md §5.1) [-]
float64 unsaturated_voltage             # control law output before saturation [V]
float64 voltage                         # commanded voltage after saturation at +-V_s [V]
bool saturated                          # the law's output was saturated
bool input_fault                        # input stale, non-finite or out of order: 0 V commanded
float64 friction_state_estimate         # friction-state observer: patch-weighted z_hat [m]; NaN without observer
float64 friction_innovation             # friction-state observer: innovation mu_m - mu_hat [-]; NaN without observer
