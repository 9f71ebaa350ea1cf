# One sample of the bench, published by the plant (simulated bench or hardware
# driver) once per control period, before the command for that period is applied.
# Symbols follow docs/model.md: s = R2*omega2 - R1*omega1 (s < 0 in traction).

std_msgs/Header header          # stamp = bench time (simulated time in lockstep mode)
uint64 step                     # plant step k; the MotorCommand answering this sample carries the same k
uint64 run_id                   # the run (set by the reset; 0 = no run); answers must carry the same
uint32 sample_token             # random per sample; the MotorCommand answering it echoes it (proves it was computed from this sample)

float64 tire_speed              # omega1, tire angular speed [rad/s]
float64 roller_speed            # omega2, roller angular speed [rad/s]
float64 current                 # i, armature current [A]
float64 commanded_voltage       # voltage last commanded to the bench (held) [V]
float64 applied_voltage         # voltage applied to the armature after safety rules and the clip to +-V_s [V]

float64 roller_surface_speed    # v = R2*omega2, "vehicle" speed [m/s]
float64 slip_velocity           # s = R2*omega2 - R1*omega1 [m/s]
float64 slip_ratio              # lambda = s / max(R2|omega2|, R1|omega1|, 0.01 m/s) [-]

uint8 FRICTION_SIMULATED=0      # mu is the simulated truth
uint8 FRICTION_ESTIMATED=1      # mu is estimated (e.g. from roller deceleration and the load model)
uint8 FRICTION_MEASURED=2       # mu is measured (load cell and torque sensor)
float64 friction_coefficient    # mu [-]
uint8 friction_source           # one of FRICTION_*
float64 normal_load             # F_n [N]
float64 mean_bristle_deflection # mean bristle deflection z over the contact patch [m]; 0 for static maps

# Status flags of this sample.
bool command_timeout            # no valid command within the timeout: 0 V applied
bool emergency_stop_latched     # e-stop latched: 0 V until cleared
bool voltage_clipped            # the command exceeded +-V_s and was clipped
bool command_rejected           # the command was not finite: 0 V applied
bool over_current_tripped       # |i| exceeded the current limit: 0 V latched until reset
bool over_speed_tripped         # a speed exceeded its limit: 0 V latched until reset
bool command_conflict           # since the last sample a foreign, unauthenticated or duplicate command came (rejected; see the counters)
bool speed_estimate_reinitialising  # hardware: the encoder speed estimators restarted or were re-referenced (encoder jump, sample stall) and are settling: omega1, omega2 (and mu) are not yet measurements; always false simulated
bool sample_rate_implausible    # hardware: the device streams far faster than its declared period: speeds from its counts are wrong by that factor

# Counters since the last reset (never decrease within a run).
uint64 clipped_commands
uint64 rejected_commands
uint64 timed_out_steps
uint64 foreign_commands         # rejected: another run_id, or no sample of this run with that step and token
uint64 duplicate_commands       # rejected: a second answer for a step already answered (the first was applied)
uint64 unauthenticated_commands # rejected: answers a published sample of this run without the run's command key (wrong or no mac)
