"""The machine check's real measurement source: child processes on this PC (ROS-free here).

- :meth:`LiveMeasurements.platform`: :func:`tirebench_bringup.platform_facts.read_platform_facts`;
- :meth:`LiveMeasurements.timer_latency`: one child, :mod:`tirebench_bringup.timer_latency_probe`;
- :meth:`LiveMeasurements.ping_pong`: one ping and one pong process
  (:mod:`tirebench_bringup.paced_ping_pong`), started once and asked for one run at a time,
  both switched to each policy before its run — the policies interleaved at each rate, so a
  drift of the machine's load falls on both alike.  They run on a graph of their own:
  loopback-only discovery and a ROS domain ID claimed with the lock the launcher and the
  tests use (:func:`tirebench_bringup.ros_environment.claim_domain_id`), so a running bench
  never sees them, nor they it.

This module starts processes and reads their JSON lines; it imports no ROS itself.
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import tempfile
import threading
from collections.abc import Mapping, Sequence
from typing import IO

from tirebench_bringup.machine_check import Latency, PingPongRun, PlatformFacts, TimerLatency
from tirebench_bringup.platform_facts import read_platform_facts
from tirebench_bringup.ros_environment import claim_domain_id, ros_environment

TOPIC_PREFIX = "/tirebench_doctor"
READY_TIMEOUT = 60.0  # s for a pair to start, discover each other and prime (a loaded machine)
RUN_GRACE = 15.0  # s a run may take beyond its own length before it counts as hung
STOP_TIMEOUT = 5.0


class _Child:
    """A child process whose stdout lines are read by a thread (a read with a timeout)."""

    def __init__(self, name: str, command: list[str], env: Mapping[str, str]) -> None:
        self.name = name
        self.stderr: IO[bytes] = tempfile.TemporaryFile()
        self.process = subprocess.Popen(
            command,
            env=dict(env),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            text=True,
        )
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, name=f"{name}-stdout", daemon=True).start()

    def _read(self) -> None:
        assert self.process.stdout is not None  # opened as a pipe
        for line in self.process.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def send(self, line: str) -> None:
        assert self.process.stdin is not None  # opened as a pipe
        self.process.stdin.write(line + "\n")
        self.process.stdin.flush()

    def json_line(self, timeout: float) -> dict[str, object] | str:
        """The next JSON object it prints, or why there is none (ended, timed out, garbage)."""
        try:
            line = self.lines.get(timeout=timeout)
        except queue.Empty:
            return f"{self.name} said nothing for {timeout:g} s"
        if line is None:
            return f"{self.name} ended (status {self.process.wait()}): {self.error_tail()}"
        try:
            value = json.loads(line)
        except json.JSONDecodeError:
            return f"{self.name} printed {line.strip()[:200]!r}"
        return value if isinstance(value, dict) else f"{self.name} printed {value!r}"

    def error_tail(self) -> str:
        self.stderr.seek(0)
        lines = self.stderr.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no message"

    def stop(self) -> None:
        """End it: stdin closed (the ping's end), SIGTERM, SIGKILL after ``STOP_TIMEOUT``."""
        if self.process.stdin is not None:
            try:
                self.process.stdin.close()
            except OSError:
                pass
        if self.process.poll() is None:
            self.process.terminate()
        try:
            self.process.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.stderr.close()


def _failed_run(policy: str, rate: float, problem: str) -> PingPongRun:
    return PingPongRun(policy, rate, 0, 0, 0, 0, Latency(), problem)


class LiveMeasurements:
    """The measurement source of ``tirebench doctor realtime`` (module docstring)."""

    def __init__(self, python: str = sys.executable, env: Mapping[str, str] | None = None) -> None:
        self.python = python
        self.env = env

    def platform(self) -> PlatformFacts:
        return read_platform_facts()

    def timer_latency(self, policy: str, rate_hz: float, seconds: float) -> TimerLatency:
        command = [self.python, "-m", "tirebench_bringup.timer_latency_probe"]
        command += ["--policy", policy, "--rate", repr(rate_hz), "--seconds", repr(seconds)]
        try:
            done = subprocess.run(
                command, env=self.env, capture_output=True, text=True, timeout=seconds + RUN_GRACE
            )
        except subprocess.TimeoutExpired:
            return TimerLatency(policy, rate_hz, Latency(), f"no result in {seconds + RUN_GRACE} s")
        lines = done.stdout.strip().splitlines()
        try:
            return TimerLatency.from_json(json.loads(lines[-1]))
        except (IndexError, ValueError):
            tail = (done.stderr.strip().splitlines() or ["no message"])[-1]
            return TimerLatency(policy, rate_hz, Latency(), f"probe exit {done.returncode}: {tail}")

    def ping_pong(
        self, policies: Sequence[str], rates: Sequence[float], seconds: float
    ) -> list[PingPongRun]:
        claim = claim_domain_id()
        env = ros_environment(claim.domain_id, base=self.env)
        lifetime = len(policies) * len(rates) * (seconds + RUN_GRACE) + READY_TIMEOUT
        module = [self.python, "-m", "tirebench_bringup.paced_ping_pong"]
        topics = ["--topics", TOPIC_PREFIX]
        children: list[_Child] = []
        try:
            pong = _Child("pong", [*module, "pong", *topics, "--lifetime", repr(lifetime)], env)
            children.append(pong)
            ping = _Child("ping", [*module, "ping", *topics], env)
            children.append(ping)
            # A child that fails or falls silent ends every run after it; a policy refused
            # ends that policy's runs only.
            broken = _answer(pong, READY_TIMEOUT) or _answer(ping, READY_TIMEOUT)
            refused: dict[str, str] = {}
            runs = []
            for rate in rates:
                for policy in policies:
                    if not broken and policy not in refused:
                        broken, refused[policy] = self._switch(policy, pong, ping)
                        if not refused[policy]:
                            del refused[policy]
                    if problem := broken or refused.get(policy, ""):
                        runs.append(_failed_run(policy, rate, problem))
                        continue
                    ping.send(f"run {rate!r} {seconds!r}")
                    answer = ping.json_line(seconds + RUN_GRACE)
                    try:
                        runs.append(PingPongRun.from_json(answer))
                    except ValueError as error:
                        broken = answer if isinstance(answer, str) else str(error)
                        runs.append(_failed_run(policy, rate, broken))
            return runs
        finally:
            for child in children:
                child.stop()
            claim.release()

    @staticmethod
    def _switch(policy: str, pong: _Child, ping: _Child) -> tuple[str, str]:
        """Both processes to ``policy`` (the pong first: it answers the ping's priming); the
        children's failure ('' = none) and the policy's refusal ('' = none)."""
        for child in (pong, ping):
            child.send(f"policy {policy}")
            answer = child.json_line(RUN_GRACE)
            if isinstance(answer, str):
                return answer, ""
            if answer.get("problem"):
                return "", f"{child.name}: policy {policy} refused: {answer['problem']}"
        return "", ""


def _answer(child: _Child, timeout: float) -> str:
    """'' when the child's next line reports no problem, else the problem."""
    answer = child.json_line(timeout)
    if isinstance(answer, str):
        return answer
    return str(answer.get("problem") or "")
