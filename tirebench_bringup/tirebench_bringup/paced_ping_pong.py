"""The bare paced ping-pong of the machine check: two processes, PlantState → MotorCommand.

What the bench's real-time exchange is without the bench: the *ping* process publishes a
PlantState on each tick of its wall-clock period (blocking until ``rt_busy_wait`` before the
tick, then spinning, as the plant ticks: :class:`tirebench_node.realtime.TickTimer`); the
*pong* process answers each with a MotorCommand echoing its step, run id and sample token.
Both take their messages by hand, raw, the few fields read by their CDR layout
(:class:`tirebench_node.node_runtime.MessageWaiter`, :mod:`tirebench_node.layout_take`), and
refill one pre-allocated message per publication, as the plant and the controller do.  The
counts follow the plant's rules (:class:`tirebench_bringup.machine_check.PingPongRun`).

    python -m tirebench_bringup.paced_ping_pong pong --topics /tirebench_doctor
    python -m tirebench_bringup.paced_ping_pong ping --topics /tirebench_doctor

Both talk JSON lines with their parent over stdin and stdout.  The pong prints
``{"ready": true, ...}`` once its entities exist; the ping once the pong has answered
``PRIMING_ANSWERS`` samples in a row (discovery, the first allocations and page faults are
then behind both).  ``policy normal|fifo`` switches the process (both are told, the pong
first) and is answered ``{"policy": ..., "problem": ""}``; ``run RATE SECONDS`` (the ping)
primes again, runs, and is answered with :class:`PingPongRun`'s fields.  Both end at the end
of their stdin.  Run by :mod:`tirebench_bringup.live_measurements` on a domain of its own, on
loopback.

Bounded: each tick blocks for all of its period but ≤ 200 µs; a run lasts ``SECONDS`` (at
most 10) plus its drain; under fifo both processes run with the nodes' real-time bounds
(:func:`tirebench_node.realtime.apply`: RLIMIT_RTTIME and the SIGXCPU demoter); the pong also
ends after ``--lifetime`` seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import random
import sys
import threading
import time
from dataclasses import asdict

import rclpy
from rclpy.node import Node

from tirebench_bringup.machine_check import (
    FIFO,
    FIFO_PRIORITY,
    NORMAL,
    TIMEOUT_PERIODS,
    Latency,
    PingPongRun,
)
from tirebench_msgs.msg import MotorCommand, PlantState
from tirebench_node import realtime
from tirebench_node.layout_take import LayoutReader, TakenCommand, TakenState
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter
from tirebench_node.topics import BENCH_QOS

PRIMING_ANSWERS = 20  # answered in a row before the ping says it is ready
READY_TIMEOUT = 30.0  # s for the pong to be discovered and answer
MAX_SECONDS = 10.0
MAX_RATE = 10_000.0
MIN_DRAIN = 0.02  # s: answers still in flight after the last tick
MATCH_POLL = 0.01  # s between looks at the graph while the pair discovers each other


def apply_policy(policy: str) -> str:
    """Put every thread of this process (the DDS ones too) under ``policy``; '' or why not.

    fifo: SCHED_FIFO at the bench's priority with the nodes' bounds (RLIMIT_RTTIME, the
    demoter); normal: back to SCHED_OTHER."""
    wanted = "fifo" if policy == FIFO else "other"
    priority = FIFO_PRIORITY if policy == FIFO else 0
    applied = realtime.apply(realtime.RealtimeOptions(policy=wanted, priority=priority))
    return "" if applied.policy == wanted else ("; ".join(applied.problems) or applied.policy)


def _commands() -> queue.Queue[str | None]:
    """stdin's lines, read by a thread (None: its end), for a loop that must not block on it."""
    lines: queue.Queue[str | None] = queue.Queue()

    def read() -> None:
        for line in sys.stdin:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=read, name="commands", daemon=True).start()
    return lines


def _reply(**values: object) -> None:
    print(json.dumps(values), flush=True)


def run_pong(node: Node, topics: str, lifetime: float) -> None:
    """Answer every PlantState and switch policy when told, until stdin ends (the parent is
    gone), rclpy shuts down or ``lifetime`` ends."""
    reader = LayoutReader(
        PlantState, "tirebench_msgs/msg/PlantState", TakenState, TakenState.FIELDS
    )
    subscription = node.create_subscription(
        PlantState, f"{topics}/state", lambda _d: None, BENCH_QOS,
        callback_group=ManualTakeGroup(), raw=True,
    )  # fmt: skip
    publisher = node.create_publisher(MotorCommand, f"{topics}/command", BENCH_QOS)
    command = MotorCommand()
    waiter = MessageWaiter(node, [subscription])
    commands = _commands()
    _reply(ready=True, problem="")
    end = time.monotonic() + lifetime
    while rclpy.ok() and time.monotonic() < end:
        while (data := waiter.take(subscription)) is not None:
            state = reader.read(data)
            if state is None:
                continue  # not a PlantState: nothing to echo
            command.step, command.run_id = state.step, state.run_id
            command.sample_token = state.sample_token
            publisher.publish(command)
        if not commands.empty():
            line = commands.get()
            if line is None:
                return
            words = line.split()
            policy = words[1] if words[:1] == ["policy"] and len(words) == 2 else ""
            _reply(policy=policy, problem=apply_policy(policy) if policy else f"bad {line!r}")
        waiter.wait(0.05)


class Ping:
    """The ticking side: publishes the samples, takes the answers, counts (module docstring)."""

    def __init__(self, node: Node, topics: str) -> None:
        self.reader = LayoutReader(
            MotorCommand, "tirebench_msgs/msg/MotorCommand", TakenCommand, TakenCommand.FIELDS
        )
        self.subscription = node.create_subscription(
            MotorCommand, f"{topics}/command", lambda _d: None, BENCH_QOS,
            callback_group=ManualTakeGroup(), raw=True,
        )  # fmt: skip
        self.publisher = node.create_publisher(PlantState, f"{topics}/state", BENCH_QOS)
        self.state = PlantState()
        self.waiter = MessageWaiter(node, [self.subscription])
        self.run_id = 0

    def _publish(self, step: int, token: int) -> None:
        self.state.step, self.state.run_id, self.state.sample_token = step, self.run_id, token
        self.publisher.publish(self.state)

    def prime(self) -> str:
        """Until the pong answers ``PRIMING_ANSWERS`` samples in a row; '' or what failed."""
        self.run_id += 1
        deadline = time.monotonic() + READY_TIMEOUT
        # Matched both ways before the first sample (else it waits out a lost one).
        while (
            self.publisher.get_subscription_count() < 1
            or self.subscription.get_publisher_count() < 1
        ) and time.monotonic() < deadline:
            self.waiter.wait(MATCH_POLL)
        in_a_row, step = 0, 0
        while in_a_row < PRIMING_ANSWERS:
            if time.monotonic() > deadline:
                return (
                    f"the pong answered no {PRIMING_ANSWERS} samples in a row "
                    f"in {READY_TIMEOUT:g} s"
                )
            token = random.getrandbits(32)
            self._publish(step, token)
            answered, give_up = False, time.monotonic() + 0.5
            while not answered and time.monotonic() < give_up:
                self.waiter.wait(give_up - time.monotonic())
                while (data := self.waiter.take(self.subscription)) is not None:
                    answer = self.reader.read(data)
                    if answer is None:
                        continue  # not a MotorCommand
                    answered |= (answer.run_id, answer.step, answer.sample_token) == (
                        self.run_id, step, token,
                    )  # fmt: skip
            in_a_row = in_a_row + 1 if answered else 0
            step += 1
        return ""

    def measure(self, policy: str, rate_hz: float, seconds: float) -> PingPongRun:
        """One paced run at ``rate_hz`` for ``seconds`` (counts: :class:`PingPongRun`)."""
        problem = self.prime()
        if problem:
            return PingPongRun(policy, rate_hz, 0, 0, 0, 0, Latency(), problem)
        demotions = realtime.demotions
        period = 1.0 / rate_hz
        count = max(round(rate_hz * seconds), 1)
        tokens = [random.getrandbits(32) for _ in range(count)]
        published = [math.nan] * count
        answered = [math.nan] * count
        late = timed_out = 0
        current = -1  # the step published last
        timer = realtime.TickTimer(realtime.DEFAULT_BUSY_WAIT)
        newest_answer = time.monotonic()
        end_tick = math.inf  # when the tick after the last one would be

        def take() -> bool:
            nonlocal late, newest_answer
            while (data := self.waiter.take(self.subscription)) is not None:
                answer, now = self.reader.read(data), time.monotonic()
                if answer is None:
                    continue  # not a MotorCommand
                step = answer.step
                if (
                    answer.run_id == self.run_id
                    and 0 <= step < count
                    and answer.sample_token == tokens[step]
                    and math.isnan(answered[step])
                ):
                    answered[step] = now
                    newest_answer = now
                    late += step < current or now >= end_tick
            return False

        next_tick = time.monotonic() + period
        for step in range(count):
            timer.wait_until(next_tick, self.waiter.wait, take)
            now = time.monotonic()
            # The plant's timeout: at this tick the newest command is too old to count.
            timed_out += now - newest_answer > TIMEOUT_PERIODS * period
            current = step
            published[step] = time.monotonic()
            self._publish(step, tokens[step])
            next_tick += period
            if now - next_tick > 10 * period:
                next_tick = now  # far behind (the process was stopped): no burst of ticks
        end_tick = next_tick
        drain_end = time.monotonic() + max(TIMEOUT_PERIODS * period, MIN_DRAIN)
        while any(map(math.isnan, answered)) and (left := drain_end - time.monotonic()) > 0:
            self.waiter.wait(left)
            take()
        trips = [a - p for a, p in zip(answered, published, strict=True) if not math.isnan(a)]
        demoted = (
            "demoted to SCHED_OTHER during the run (RLIMIT_RTTIME)"
            if realtime.demotions > demotions
            else ""
        )
        return PingPongRun(
            policy, rate_hz, count, late, timed_out, count - len(trips), Latency.of(trips), demoted
        )


def run_ping(node: Node, topics: str) -> None:
    """Prime, then answer the commands of stdin: ``policy NAME``, ``run RATE SECONDS``."""
    ping = Ping(node, topics)
    problem = ping.prime()
    _reply(ready=not problem, problem=problem)
    policy = NORMAL
    for line in sys.stdin:
        words = line.split()
        if words[:1] == ["policy"] and len(words) == 2:
            policy = words[1]
            _reply(policy=policy, problem=apply_policy(policy))
            continue
        try:
            rate, seconds = float(words[1]), float(words[2])
        except (IndexError, ValueError):
            rate = seconds = math.nan
        if not (words[:1] == ["run"] and 0 < rate <= MAX_RATE and 0 < seconds <= MAX_SECONDS):
            run = PingPongRun(policy, rate, 0, 0, 0, 0, Latency(), f"bad request {line!r}")
        elif problem:
            run = PingPongRun(policy, rate, 0, 0, 0, 0, Latency(), problem)
        else:
            run = ping.measure(policy, rate, seconds)
        print(json.dumps(asdict(run)), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("role", choices=("ping", "pong"))
    parser.add_argument("--topics", required=True, help="topic prefix of this pair")
    parser.add_argument("--lifetime", type=float, default=120.0, help="pong: s at most")
    args = parser.parse_args(argv)
    rclpy.init(args=[])
    try:
        node = Node(f"doctor_{args.role}")
        if args.role == "pong":
            run_pong(node, args.topics, args.lifetime)
        else:
            run_ping(node, args.topics)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
