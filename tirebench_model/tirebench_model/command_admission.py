"""Which ``MotorCommand`` a plant may apply: only the first answer of this run's controller to a
sample it published.  The simulated plant and the hardware driver share it.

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
3. with the run's command key (:mod:`tirebench_model.command_authentication`): its ``mac``
   is the key's code of its run, step, token and voltage (else *unauthenticated*: a node that
   echoes this run's identity without being its controller — never applied, whether it comes
   before or after the controller's answer);
4. no answer for that step was admitted yet (else *duplicate*: the step is answered twice —
   with a key, both answers are the controller's, i.e. its command repeated; without one, a
   second command source echoing this run, and the first answer, whoever sent it, was applied);
5. lockstep: it answers the step the plant waits for (an answer to a step
   that already ran at 0 V after its timeout is *late*, ignored, not a fault);
   real time: it is not older than the newest admitted answer (else *late*).

Foreign, unauthenticated and duplicate commands are counted and flagged in the next sample
(``PlantState.command_conflict``); they invalidate the run.  Each decision is O(1): a few
integer comparisons, a slot of a fixed ring, and (only for a command that echoes a published
sample) one keyed BLAKE2b of 28 bytes — a flood costs the plant per message, never more.

Without a key (nodes started by hand) rule 3 is skipped: that guards against mistakes, not
against a hostile node (docs/threat-model.md).

ROS-free: the plant node feeds it numbers.
"""

from __future__ import annotations

import enum
import random

from tirebench_model.command_authentication import CommandAuthenticator


class Admission(enum.Enum):
    ACCEPTED = "accepted"
    FOREIGN = "foreign"  # another run, or not an answer to a sample of this run
    UNAUTHENTICATED = "unauthenticated"  # echoes a published sample, without the run's key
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
        authenticator: the run's command key (None: unauthenticated, rule 3 skipped).
    """

    def __init__(
        self,
        check_identity: bool = True,
        window: int = 1024,
        authenticator: CommandAuthenticator | None = None,
    ) -> None:
        self.check_identity = check_identity
        self.window = window
        self.authenticator = authenticator if check_identity else None
        self._random = random.Random()
        self.reset(0)

    @property
    def authenticated(self) -> bool:
        """Whether every admitted command carried the run's command key (rule 3 applies)."""
        return self.authenticator is not None

    def reset(self, run_id: int) -> None:
        """A new run (the plant's reset): forget every sample and answer, zero the counters."""
        self.run_id = int(run_id)
        self._samples: list[tuple[int, int] | None] = [None] * self.window  # slot -> (step, token)
        self._answered: list[int] = [-1] * self.window  # slot -> step answered
        self.newest_answered = -1
        self.newest_published = -1
        self.foreign_commands = 0
        self.unauthenticated_commands = 0
        self.duplicate_commands = 0
        self._conflict = False

    def published(self, step: int) -> int:
        """Note that sample ``step`` is being published; its token (PlantState.sample_token)."""
        if not self.check_identity:
            return 0
        self.newest_published = step
        slot = step % self.window
        held = self._samples[slot]
        if held is not None and held[0] == step:
            return held[1]  # the same sample again (an autostart plant republishes state 0)
        token = self._random.getrandbits(32)
        self._samples[slot] = (step, token)
        return token

    def take_conflict(self) -> bool:
        """Whether a foreign, unauthenticated or duplicate command came since the last call (the
        sample's flag)."""
        conflict, self._conflict = self._conflict, False
        return conflict

    def admit(
        self,
        run_id: int,
        step: int,
        token: int,
        voltage: float,
        mac: int,
        current_step: int,
        lockstep: bool,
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
        authenticator = self.authenticator
        if authenticator is not None and not authenticator.verify(
            run_id, step, token, voltage, mac
        ):
            return self._reject(Admission.UNAUTHENTICATED)
        if self._answered[slot] == step:
            return self._reject(Admission.DUPLICATE)
        if (lockstep and step != current_step) or step < self.newest_answered:
            return Admission.LATE
        self._answered[slot] = step
        self.newest_answered = step
        return Admission.ACCEPTED

    def malformed(self) -> Admission:
        """Bytes on the command topic that are no command at all: foreign (they answer nothing)."""
        return self._reject(Admission.FOREIGN)

    def _reject(self, admission: Admission) -> Admission:
        if admission is Admission.FOREIGN:
            self.foreign_commands += 1
        elif admission is Admission.UNAUTHENTICATED:
            self.unauthenticated_commands += 1
        else:
            self.duplicate_commands += 1
        self._conflict = True
        return admission
