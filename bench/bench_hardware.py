"""Benchmark of the hardware protocol, driver logic and device model (issue 8): prints one JSON
document.

At the bench's 1 kHz the host must, every millisecond, decode one STATE
frame, run the driver's per-sample work (four encoder filters, calibration,
μ, the safety rules) and encode one COMMAND; the device simulator must
integrate one period of the bench and encode its STATE.  Goals, as fractions
of the 1 ms period (the rest is for ROS and the controller):

- frame decode + encode: < 5 %   (≥ 20 000 round trips/s)
- driver per-sample logic: < 20 %
- firmware model period (bench at 8 m/s, lugre_distributed N = 50): < 50 %

Also reported: the in-memory hardware-in-the-loop closed loop (driver logic
+ firmware model + backstepping controller, no ROS) in steps per second.
Each figure is the best of ``--repeat`` blocks.  The `bench` set keeps
K_f ≠ K_m: its motor model is not energy-conserving.

Run: PYTHONPATH=tirebench_bringup:tirebench_plant:tirebench_trajectory:tirebench_control \\
     python bench/bench_hardware.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable

PERIOD = 1e-3


def best_of(repeat: int, function: Callable[[], float]) -> float:
    return min(function() for _ in range(repeat))


def framing(repeat: int, count: int) -> dict:
    from tirebench_hardware import protocol as P

    state = P.StatePacket(1, 2, 3, 4, 2048, 0, 0, 3.5, 5, 9, 0, 0)
    command = P.CommandPacket(1, 1, 0, 3.5)

    def run() -> float:
        decoder = P.FrameDecoder(accept=P.Direction.DEVICE_TO_HOST)
        start = time.perf_counter()
        for _ in range(count):
            decoder.feed(P.encode_frame(state))
            P.encode_frame(command)
        return (time.perf_counter() - start) / count

    per_round_trip = best_of(repeat, run)
    return {
        "seconds_per_round_trip": per_round_trip,
        "round_trips_per_s": 1.0 / per_round_trip,
        "fraction_of_period": per_round_trip / PERIOD,
        "goal_fraction": 0.05,
        "meets_goal": per_round_trip / PERIOD < 0.05,
    }


def firmware_and_driver(repeat: int, count: int) -> tuple[dict, dict]:
    from tirebench_hardware import protocol as P
    from tirebench_hardware.device_firmware import DeviceConfig
    from tirebench_hardware.loopback import LoopbackBench
    from tirebench_model.parameters import load_parameter_set

    params = load_parameter_set("bench")
    hil = LoopbackBench(params, DeviceConfig(pacing="host"))
    hil.connect()
    hil.reset(8.21 / params.tire_radius, 8.0 / params.roller_radius, 0.75)
    hil.advance()

    def firmware_run() -> float:
        firmware = hil.firmware
        start = time.perf_counter()
        for _ in range(count):
            firmware.advance(hil.now)
            hil.now += PERIOD
            firmware.report_sample()
            firmware.take_output()
        return (time.perf_counter() - start) / count

    firmware_cost = best_of(repeat, firmware_run)
    # The driver's per-sample work on real STATE packets of the cruise.
    packets = []
    for _ in range(count * repeat):
        hil.firmware.advance(hil.now)
        hil.now += PERIOD
        packets.append(hil.firmware.state_packet())
    core = hil.core
    chunks = [packets[i * count : (i + 1) * count] for i in range(repeat)]

    remaining = iter(chunks)  # each run takes the next chunk (fresh packets for every run)

    def driver_run() -> float:
        batch = next(remaining)
        start = time.perf_counter()
        for packet in batch:
            sample = core.on_packet(packet, hil.now)
            core.on_command(sample.step, 7.2, hil.now)
        return (time.perf_counter() - start) / len(batch)

    driver_cost = best_of(repeat, driver_run)
    assert isinstance(packets[0], P.StatePacket)
    return (
        {
            "seconds_per_period": firmware_cost,
            "fraction_of_period": firmware_cost / PERIOD,
            "goal_fraction": 0.5,
            "meets_goal": firmware_cost / PERIOD < 0.5,
        },
        {
            "seconds_per_sample": driver_cost,
            "fraction_of_period": driver_cost / PERIOD,
            "goal_fraction": 0.2,
            "meets_goal": driver_cost / PERIOD < 0.2,
        },
    )


def loopback_closed_loop(steps: int) -> dict:
    from tirebench_control.controller_factory import build_controller
    from tirebench_control.signals import Measurement, reference_point
    from tirebench_hardware.device_firmware import DeviceConfig
    from tirebench_hardware.loopback import LoopbackBench
    from tirebench_model.friction import make_friction_model
    from tirebench_model.parameters import load_parameter_set
    from tirebench_trajectory.maneuver_presets import initial_bench_state, load_maneuver

    params = load_parameter_set("bench")
    trajectory = load_maneuver("ramp", params).trajectory(params)
    reference = trajectory.sample_steps(PERIOD, 0, steps + 1)
    start_state = initial_bench_state(trajectory, params)
    law = build_controller("backstepping", params, make_friction_model(params))
    hil = LoopbackBench(params, DeviceConfig(pacing="host"))
    hil.connect()
    hil.reset(start_state.tire_speed, start_state.roller_speed, start_state.current)
    published = hil.advance()
    wall = time.perf_counter()
    for _ in range(steps):
        sample = published[-1]
        point = reference_point(reference, index=sample.step, time=sample.time)
        output = law.compute(
            Measurement(sample.tire_speed, sample.roller_speed, sample.current, sample.time), point
        )
        hil.command(sample.step, output.voltage)
        published = hil.advance()
    elapsed = time.perf_counter() - wall
    return {
        "steps": steps,
        "wall_s": elapsed,
        "steps_per_s": steps / elapsed,
        "real_time_factor": steps * PERIOD / elapsed,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    args = parser.parse_args()
    repeat, count, steps = (2, 500, 500) if args.quick else (5, 2000, 3000)
    firmware, driver = firmware_and_driver(repeat, count)
    report = {
        "benchmark": "tirebench_plant hardware protocol, driver logic, device model",
        "parameter_set": "bench (K_f != K_m: the motor model is not energy-conserving)",
        "control_period_s": PERIOD,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "framing": framing(repeat, count),
        "driver_sample": driver,
        "firmware_period": firmware,
        "loopback_closed_loop": loopback_closed_loop(steps),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
