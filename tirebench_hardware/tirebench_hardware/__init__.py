"""The real bench: its serial protocol and the driver's building blocks, without ROS.

==========================  ==================================================
module                      what it is
==========================  ==================================================
``protocol``                framing (COBS + CRC-16), versioned packet layouts
``link``                    the host's serial port: open, handshake, frames
``link_supervisor``         the driver's link thread: connect, read, reconnect
``driver_core``             the driver's logic: samples, commands, reset
``driver_settings``         the driver's own settings (timeouts, estimators, calibrations)
``device_session``          the device connected to: handshake check, sequence, boots
``step_mapping``            device sample ↔ plant step k and bench time t_k
``sample_estimation``       counts → speeds, plausibility, i, F_n and μ of a sample
``sample_plausibility``     counts the bench could have produced: jumps, stalls, rate
``friction_estimate``       μ from the shaft torque, or from the roller's deceleration
``command_forwarding``      which commands count, the safety rules, 0 V on timeout
``plant_sample``            one published hardware sample
``driver_counters``         what the driver counts (its diagnostics' figures)
``device_firmware``         the microcontroller as a model (protocol, watchdog)
``fault_injection``         damaged frames for tests
``loopback``                driver logic + firmware model joined in memory (tests, benchmarks)
==========================  ==================================================

docs/hardware_protocol.md is the protocol's specification; the device simulator behind a
pseudo-terminal is :mod:`tirebench_plant.device_simulator`.
"""
