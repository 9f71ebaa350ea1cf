"""Which ``MotorCommand`` a plant may apply: only the first answer of this run's controller to a
sample it published.

The run identity (README, *Run identity*): the launcher picks a random
nonzero 64-bit ``run_id`` and sets it with the plant's reset; the plant stamps
it on every ``PlantState``, the controller echoes it.  On top of that every
``PlantState`` carries a random 32-bit ``sample_token`` that the answering
command echoes.  A command is admitted only if

1. its ``run_id`` is the plant's run (else *foreign*: another run, a replay,
   a node left over from an earlier launch);
2. its ``(step, sample_token)`` is a sample this plant published since the
   reset (else *foreign* too).  This is what keeps a command for step s + 1
   that was computed *before* sample s + 1 existed — and arrives just after
   the plant moved to s + 1 — from being taken as its answer: nobody can
   know the token of s + 1 before the plant publishes it;
3. no answer for that step was admitted yet (else *duplicate*: a second
   command source that echoes this run's identity — the first answer wins,
   the second is never applied);
4. lockstep: it answers the step the plant waits for (an answer to a step
   that already ran at 0 V after its timeout is *late*, ignored, not a fault);
   real time: it is not older than the newest admitted answer (else *late*).

Foreign and duplicate commands are counted and flagged in the next sample
(``PlantState.command_conflict``); they invalidate the run.

This guards against mistakes, not against a hostile node: anyone on the
graph reads ``PlantState`` and can echo it (the pip Fast DDS build has no
DDS-Security; a real install would use SROS2 for that).

ROS-free: the plant node feeds it numbers.
"""

from __future__ import annotations

import enum
import random


class Admission(enum.Enum):
    ACCEPTED = "accepted"
    FOREIGN = "foreign"  # another run, or not an answer to a sample of this run
    DUPLICATE = "duplicate"  # a second answer for a step already answered
    LATE = "late"  # a valid answer that comes too late to be applied (not a fault)


class CommandAdmission:
    """The rules of the module docstring for one plant.

    Args:
        check_identity: False restores the step-only rule (a command for the
            awaited step is applied, whoever sent it) — for the benchmark's
            A/B of the check's cost only.
        window: how many recent samples are remembered (a command older than
            that is late).
    """

    def __init__(self, check_identity: bool = True, window: int = 1024) -> None:
        self.check_identity = check_identity
        self.window = window
        self._random = random.Random()
        self.reset(0)

    def reset(self, run_id: int) -> None:
        """A new run (the plant's reset): forget every sample and answer, zero the counters."""
        self.run_id = int(run_id)
        self._samples: list[tuple[int, int] | None] = [None] * self.window  # slot -> (step, token)
        self._answered: list[int] = [-1] * self.window  # slot -> step answered
        self.newest_answered = -1
        self.foreign_commands = 0
        self.duplicate_commands = 0
        self._conflict = False

    def published(self, step: int) -> int:
        """Note that sample ``step`` is being published; its token (PlantState.sample_token)."""
        if not self.check_identity:
            return 0
        slot = step % self.window
        held = self._samples[slot]
        if held is not None and held[0] == step:
            return held[1]  # the same sample again (an autostart plant republishes state 0)
        token = self._random.getrandbits(32)
        self._samples[slot] = (step, token)
        return token

    def take_conflict(self) -> bool:
        """Whether a foreign or duplicate command came since the last call (the sample's flag)."""
        conflict, self._conflict = self._conflict, False
        return conflict

    def admit(
        self, run_id: int, step: int, token: int, current_step: int, lockstep: bool
    ) -> Admission:
        """Decide about one command; ``current_step`` is the newest sample published."""
        if not self.check_identity:
            if step == current_step if lockstep else step <= current_step:
                return Admission.ACCEPTED
            return Admission.LATE
        if run_id != self.run_id:
            return self._reject(Admission.FOREIGN)
        if step > current_step:
            return self._reject(Admission.FOREIGN)  # answers a sample not yet published
        if current_step - step >= self.window:
            return Admission.LATE
        slot = step % self.window
        if self._samples[slot] != (step, token):
            return self._reject(Admission.FOREIGN)
        if self._answered[slot] == step:
            return self._reject(Admission.DUPLICATE)
        if (lockstep and step != current_step) or step < self.newest_answered:
            return Admission.LATE
        self._answered[slot] = step
        self.newest_answered = step
        return Admission.ACCEPTED

    def _reject(self, admission: Admission) -> Admission:
        if admission is Admission.FOREIGN:
            self.foreign_commands += 1
        else:
            self.duplicate_commands += 1
        self._conflict = True
        return admission
