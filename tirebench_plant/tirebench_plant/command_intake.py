"""How a plant takes its ``MotorCommand``\\ s: one implementation for the simulated plant and the
hardware driver, at a bounded cost per message whatever arrives (issue 29).

Every command on ``motor_command`` — the controller's and anyone else's — lands in the plant's
one subscription, in arrival order.  The plant's loop takes them by hand (not its executor;
it waits with :class:`tirebench_node.node_runtime.MessageWaiter`): raw CDR, the five fields
read at fixed offsets (:class:`tirebench_node.layout_take.CommandReader`), judged by
:class:`tirebench_model.command_admission.CommandAdmission` (run, sample, key, first answer).
What keeps a flood of foreign commands from stopping the plant:

- **O(1) per message, nothing per rejection but a count.**  A rejected command costs its take,
  its read at fixed offsets and a few comparisons; it is not logged.  What was rejected is
  logged once a second at most, as counts with the last one's identity
  (:meth:`CommandIntake.log_rejections`, from the node's 1 Hz diagnostics timer).  A throttled
  rclpy warning per rejection — rclpy inspects the caller's frame and resolves its path on
  every call, logged or not — cost 5.8 ms a call at load 7.8 here, so 1 000 foreign commands a
  second kept the take loop from ever emptying the queue: the plant published nothing more
  and never timed out.  Measured on a bare reader of a 5 000/s flood (load 4.8): ≈ 22 µs of
  Python a message (rclpy's take) and ≈ 20 µs in Fast DDS's receive thread.
- **Batches under a flood.**  After a take that rejected commands the loop sleeps
  :data:`GATHER` instead of waking for every message (:meth:`CommandIntake.wait`): one wake-up
  per message cost more than the message.
- **The take ends in time.**  :meth:`CommandIntake.take` stops at ``until`` (the step's command
  deadline in lockstep, the tick in real time) even while commands keep arriving, so the
  timeout, its 0 V and the tick come when they are due, and (lockstep) it stops at the awaited
  answer, leaving what came after it for the next step.
- **No writer held up.**  The subscription keeps the newest 1 000 commands
  (:data:`tirebench_node.topics.COMMAND_INTAKE_QOS`): a flood beyond what the plant can take
  drops its oldest instead of filling a KEEP_ALL history, which stalls every writer of the
  topic, the controller's too.

The driver's admission runs on its main thread while its link thread publishes samples: it
passes its core's lock (``lock``), held around each decision.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext

from rclpy.node import Node
from rclpy.subscription import Subscription

from tirebench_model.command_admission import Admission, CommandAdmission
from tirebench_model.command_authentication import (
    SCHEME,
    UNAUTHENTICATED,
    CommandAuthenticator,
    key_from_environment,
)
from tirebench_msgs.msg import MotorCommand
from tirebench_node import topics
from tirebench_node.layout_take import CommandReader, TakenCommand
from tirebench_node.node_runtime import ManualTakeGroup, MessageWaiter

#: What a plant does with an admitted command (and with one it ignores): the plant's own part.
Apply = Callable[[TakenCommand | MotorCommand], Admission]
_REJECTED = (Admission.FOREIGN, Admission.UNAUTHENTICATED, Admission.DUPLICATE)
#: [s] while commands are being rejected, the plant looks again this often instead of waking
#: for each message (:meth:`CommandIntake.wait`): the most a flood adds to a lockstep answer.
GATHER = 0.001


def authenticator_from_environment() -> CommandAuthenticator | None:
    """The run's command key handed to this process (None: none; command_authentication)."""
    key = key_from_environment()
    return None if key is None else CommandAuthenticator(key)


class CommandIntake:
    """The plant's ``motor_command`` subscription and its bounded take (module docstring).

    Args:
        node: the plant or driver node.
        admission: the node's admission (counts, key); :meth:`take` feeds ``apply``, which
            calls it.
        lock: held around each ``apply`` (the driver's core lock); None: no other thread.
    """

    def __init__(
        self,
        node: Node,
        admission: CommandAdmission,
        lock: AbstractContextManager[object] | None = None,
    ) -> None:
        self.admission = admission
        self._lock: AbstractContextManager[object] = lock if lock is not None else nullcontext()
        self.reader = CommandReader()
        self.subscription: Subscription = node.create_subscription(
            MotorCommand,
            topics.MOTOR_COMMAND,
            lambda _data: None,
            topics.COMMAND_INTAKE_QOS,  # a flood drops its oldest, holds up no writer
            callback_group=ManualTakeGroup(),
            raw=True,
        )
        self._logger = node.get_logger()
        self.flooded = False  # the last take rejected commands (wait gathers them)
        self._rejected: dict[Admission, int] = dict.fromkeys(_REJECTED, 0)
        # kind, step, run_id of the last one rejected (None, None: bytes that are no command)
        self._last_rejected: tuple[Admission, int | None, int | None] | None = None

    @property
    def authentication(self) -> str:
        """For ``/diagnostics`` (``command_authentication``): the scheme, or ``none``."""
        return SCHEME if self.admission.authenticated else UNAUTHENTICATED

    def take(self, apply: Apply, until: float, stop_at_accepted: bool = False) -> None:
        """Take the commands that arrived until none is left or ``until`` (monotonic [s]) has
        passed; with ``stop_at_accepted``, also stop after the first one admitted."""
        subscription, read, lock = self.subscription, self.reader.read, self._lock
        handle, message_type = subscription.handle, subscription.msg_type
        self.flooded = False
        with handle:  # once for the batch (MessageWaiter.take holds it once per message)
            while time.monotonic() < until:
                taken = handle.take_message(message_type, True)
                if taken is None:
                    return
                command = read(taken[0])
                with lock:
                    admission = self.admission.malformed() if command is None else apply(command)
                if admission is Admission.ACCEPTED:
                    if stop_at_accepted:
                        return
                elif admission is not Admission.LATE:
                    self.flooded = True
                    self._rejected[admission] += 1
                    self._last_rejected = (
                        (admission, None, None)
                        if command is None
                        else (admission, command.step, command.run_id)
                    )

    def wait(self, waiter: MessageWaiter, timeout: float) -> None:
        """Wait up to ``timeout`` [s] for the next command.  After a take that rejected
        commands, sleep :data:`GATHER` instead (or less, never past ``timeout``): a wake-up per
        message is what a flood costs most, so its messages are taken in batches."""
        if not self.flooded:
            waiter.wait(timeout)
            return
        waiter.serve_if_due()
        time.sleep(min(GATHER, max(timeout, 0.0)))

    def log_rejections(self, run_id: int) -> None:
        """One warning for what was rejected since the last call (none: nothing logged)."""
        last = self._last_rejected
        if last is None:
            return
        counts = ", ".join(f"{n} {kind.value}" for kind, n in self._rejected.items() if n)
        kind, step, command_run = last
        what = (
            "not a MotorCommand"
            if step is None or command_run is None
            else f"step {step}, run {command_run:016x}"
        )
        self._logger.warn(
            f"commands rejected: {counts} (last: {kind.value}, {what}; this run "
            f"{run_id:016x}; key {self.authentication})"
        )
        self._rejected = dict.fromkeys(_REJECTED, 0)
        self._last_rejected = None
