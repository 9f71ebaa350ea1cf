"""The real bench: its serial protocol, the driver's building blocks and a device simulator.

==========================  ==================================================
module                      what it is
==========================  ==================================================
``protocol``                framing (COBS + CRC-16), versioned packet layouts
``calibration``             raw ADC codes ↔ SI values; fitting a calibration
``velocity_estimator``      encoder counts → speed; the slip resolution it gives
``sample_plausibility``     counts the bench could have produced: jumps, stalls, rate
``friction_estimate``       μ from the shaft torque, or from the roller's deceleration
``link``                    the host's serial port: open, handshake, frames
``driver_core``             the driver's logic without ROS (samples, commands, safety)
``link_supervisor``         the driver's link thread: connect, read, reconnect
``sensor_models``           encoder and ADC models (quantisation, noise, range)
``fault_injection``         damaged frames for tests
``device_firmware``         the microcontroller as a model (protocol, watchdog)
``device_simulator``        the firmware model behind a pseudo-terminal; CLI
``loopback``                driver logic + firmware model joined in memory (tests, benchmarks)
==========================  ==================================================

docs/hardware_protocol.md is the protocol's specification.
"""
