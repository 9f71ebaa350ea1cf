"""The driver's admission of commands: which answers count, the safety rules, 0 V when none does.

The safety rules are the plant's (:class:`~tirebench_model.safety.SafetySupervisor`):
a ``MotorCommand`` answering a published step is passed through the
supervisor and the voltage it decides is sent to the device as a COMMAND
answering that sample.  A command for a step not (yet) published, for a
step before the last reset or reconnect, or not newer than the last one
answered is ignored and counted.  When no valid command is fresh
(``command_timeout``), the driver itself answers with 0 V and counts the
step as timed out — so the device's watchdog only trips when the driver
itself stops.  E-stop and trips reach the device at once.

After every (re)connect the held command is forgotten: 0 V until a command
answers a step published after the reconnect.  With a host-paced device the
first command after a reset is awaited without timeout (as the simulated
plant does in lockstep).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from tirebench_model.safety import SafetyStatus, SafetySupervisor

from .driver_counters import DriverCounters
from .link import LinkError
from .protocol import UINT32_MODULUS, CommandMode, CommandPacket, Packet

#: Before the first step published after a reconnect: no command answers a step this early.
NO_STEP_YET = 2**63


class CommandForwarder:
    """See the module docstring.

    Args:
        supervisor: the safety rules (limits, trips, e-stop, the held command).
        counters: the driver's counters (the command figures are counted here).
        send: sends one packet to the device (raises LinkError when it is gone).
        sample_of: the device sample (mod 2³²) of a plant step.

    Attributes:
        last_step: the latest published plant step (None: none since the reset).
        awaiting_first_command: host pacing after a reset, until the first answer.
        last_status: the supervisor's decision last sent to the device.
        host_paced: the device waits for each answer (set at connect).
    """

    def __init__(
        self,
        supervisor: SafetySupervisor,
        counters: DriverCounters,
        send: Callable[[Packet], None],
        sample_of: Callable[[int], int],
    ) -> None:
        self.supervisor = supervisor
        self.counters = counters
        self._send_packet = send
        self._sample_of = sample_of
        self.host_paced = False
        self.last_step: int | None = None
        self.awaiting_first_command = False
        self.last_status = SafetyStatus()
        self._command_seq = 0
        self._pending_step: int | None = None  # published, not yet answered
        self._last_answered_step: int | None = None
        self._fresh_from_step = 0  # the first step a command may answer
        self._fresh_pending = False  # reconnected: the next published step sets it
        self._last_sent_voltage: float | None = None

    # -- the link ---------------------------------------------------------------------
    def on_connected(self, host_paced: bool, command_timeout: float) -> None:
        """A new session: its pacing and t_out [s]; the held command is forgotten."""
        self.host_paced = host_paced
        supervisor = self.supervisor
        supervisor.limits = dataclasses.replace(supervisor.limits, command_timeout=command_timeout)
        supervisor.forget_command()
        self._command_seq = 0  # HELLO started a new session on the device
        self._pending_step = None
        self._last_sent_voltage = None
        self.awaiting_first_command = False

    def on_disconnected(self) -> None:
        self.supervisor.forget_command()
        self._pending_step = None
        self._last_sent_voltage = None

    # -- the steps --------------------------------------------------------------------
    def published(self, step: int) -> None:
        """Step ``step`` was published: it awaits its answer."""
        if self._fresh_pending:  # the first step published after a reconnect
            self._fresh_from_step = step
            self._fresh_pending = False
        self.last_step = step
        self._pending_step = step

    def restart_at(self, step: int) -> None:
        """A reset (or autostart) took effect: commands count from ``step`` on."""
        self._fresh_from_step = step
        self._fresh_pending = False
        self._pending_step = None
        self._last_answered_step = None
        self.last_step = None

    def await_fresh(self) -> None:
        """Reconnected during a run: only answers to steps published from now on count."""
        self._fresh_pending = True
        self._fresh_from_step = NO_STEP_YET
        self._pending_step = None

    def restart_run(self) -> None:
        """The reset was acknowledged: trips and counters cleared, nothing sent yet."""
        supervisor = self.supervisor
        supervisor.reset()
        self.awaiting_first_command = self.host_paced
        self.last_status = SafetyStatus(emergency_stop_latched=supervisor.emergency_stop_latched)
        self._last_sent_voltage = None

    # -- commands ---------------------------------------------------------------------
    def on_command(self, step: int, voltage: float, now: float, active: bool) -> bool:
        """A ``MotorCommand`` for ``step``: forwarded (True) or ignored and counted.

        Args:
            step: the plant step it answers.
            voltage: V [V] commanded.
            now: the supervisor's clock [s].
            active: connected and running.
        """
        c = self.counters
        if not active or self.last_step is None:
            c.ignored_commands += 1
            return False
        if step < self._fresh_from_step or (
            self._last_answered_step is not None and step <= self._last_answered_step
        ):
            c.stale_commands += 1
            return False
        if step > self.last_step:
            c.unexpected_commands += 1
            return False
        if step < self.last_step:
            c.late_commands += 1
        self.supervisor.receive_command(voltage, now)
        self._last_answered_step = step
        self.awaiting_first_command = False
        if self._pending_step is not None and step >= self._pending_step:
            self._pending_step = None
        self._send_decision(step, self.supervisor.decide(now))
        c.commands_forwarded += 1
        return True

    def poll(self, now: float, sample_arrived: bool, active: bool) -> None:
        """Timeouts and changed decisions: 0 V when no command is fresh (module docstring)."""
        if not active or self.last_step is None:
            return
        status = self.supervisor.decide(now)
        if status.command_timeout:
            if self.awaiting_first_command and self.host_paced:
                # Like the plant in lockstep: the first command is awaited without timeout.
                return
            if self._pending_step is not None and (self.host_paced or sample_arrived):
                self.supervisor.count_timeout()
                step, self._pending_step = self._pending_step, None
                self._send_decision(step, status)
        elif status.applied_voltage != self._last_sent_voltage:
            self._send_decision(self.last_step, status)

    def stop_motor(self, fallback_step: int, now: float) -> None:
        """0 V now, answering the latest sample (``fallback_step`` when none was published)."""
        self.supervisor.forget_command()
        step = self.last_step if self.last_step is not None else fallback_step
        self._send_decision(step, self.supervisor.decide(now))

    def _send_decision(self, step: int, status: SafetyStatus) -> None:
        self._command_seq = (self._command_seq + 1) % UINT32_MODULUS
        packet = CommandPacket(
            self._command_seq,
            self._sample_of(step),
            int(CommandMode.VOLTAGE),
            status.applied_voltage,
        )
        self.last_status = status
        self._last_sent_voltage = status.applied_voltage
        try:
            self._send_packet(packet)
        except LinkError:
            self.counters.send_failures += 1
