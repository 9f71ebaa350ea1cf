"""The plant's admission rules for MotorCommands (run identity, issue 13; command key, issue 29),
without ROS."""

from __future__ import annotations

from tirebench_model.command_admission import Admission, CommandAdmission
from tirebench_model.command_authentication import CommandAuthenticator, new_key

RUN = 0x1234_5678_9ABC_DEF0


def test_lockstep_admits_only_this_runs_first_answer_to_a_published_sample():
    admission = CommandAdmission()
    admission.reset(RUN)
    token = admission.published(0)
    assert admission.admit(RUN ^ 1, 0, token, 0.0, 0, 0, lockstep=True) is Admission.FOREIGN
    assert (
        admission.admit(RUN, 0, token ^ 1, 0.0, 0, 0, lockstep=True) is Admission.FOREIGN
    )  # not its token
    assert (
        admission.admit(RUN, 1, token, 0.0, 0, 0, lockstep=True) is Admission.FOREIGN
    )  # not yet published
    assert admission.take_conflict() and not admission.take_conflict()
    assert admission.admit(RUN, 0, token, 0.0, 0, 0, lockstep=True) is Admission.ACCEPTED
    assert admission.admit(RUN, 0, token, 0.0, 0, 0, lockstep=True) is Admission.DUPLICATE
    assert (admission.foreign_commands, admission.duplicate_commands) == (3, 1)
    # Step 1 times out (no answer); its answer coming during step 2 is late, not a fault.
    token_1 = admission.published(1)
    token_2 = admission.published(2)
    assert admission.admit(RUN, 1, token_1, 0.0, 0, 2, lockstep=True) is Admission.LATE
    assert admission.admit(RUN, 2, token_2, 0.0, 0, 2, lockstep=True) is Admission.ACCEPTED
    assert (admission.foreign_commands, admission.duplicate_commands) == (3, 1)
    # A bogus step is foreign, however large.
    assert admission.admit(RUN, 2**64 - 1, token_2, 0.0, 0, 2, lockstep=True) is Admission.FOREIGN


def test_a_reset_forgets_the_previous_runs_samples_and_counts():
    admission = CommandAdmission()
    admission.reset(RUN)
    token = admission.published(5)
    admission.admit(RUN ^ 1, 5, token, 0.0, 0, 5, lockstep=True)
    admission.reset(0)  # run 0: nodes reset by hand
    assert admission.foreign_commands == 0
    assert (
        admission.admit(0, 5, token, 0.0, 0, 5, lockstep=True) is Admission.FOREIGN
    )  # sample of before
    token = admission.published(5)
    assert admission.admit(0, 5, token, 0.0, 0, 5, lockstep=True) is Admission.ACCEPTED


def test_realtime_admits_the_newest_answer_once():
    admission = CommandAdmission()
    admission.reset(RUN)
    tokens = {k: admission.published(k) for k in range(4)}
    assert (
        admission.admit(RUN, 2, tokens[2], 0.0, 0, 3, lockstep=False) is Admission.ACCEPTED
    )  # late, newest
    assert (
        admission.admit(RUN, 1, tokens[1], 0.0, 0, 3, lockstep=False) is Admission.LATE
    )  # older than it
    assert admission.admit(RUN, 2, tokens[2], 0.0, 0, 3, lockstep=False) is Admission.DUPLICATE
    assert admission.admit(RUN, 3, tokens[3], 0.0, 0, 3, lockstep=False) is Admission.ACCEPTED


def test_the_benchmark_switch_restores_the_step_only_rule():
    admission = CommandAdmission(check_identity=False)
    admission.reset(RUN)
    assert admission.published(0) == 0
    assert admission.admit(RUN ^ 1, 0, 99, 0.0, 0, 0, lockstep=True) is Admission.ACCEPTED
    assert admission.admit(RUN, 1, 0, 0.0, 0, 0, lockstep=True) is Admission.LATE
    assert admission.foreign_commands == admission.duplicate_commands == 0


def test_with_a_key_only_the_keys_commands_are_applied_copies_never():
    """Admission with the key: a copycat echoing run and token (no or a wrong code) is
    unauthenticated — before or after the controller's answer — and never blocks it."""
    key = new_key()
    controller = CommandAuthenticator(key)
    admission = CommandAdmission(authenticator=CommandAuthenticator(key))
    admission.reset(RUN)
    token = admission.published(0)
    good = controller.mac(RUN, 0, token, 5.0)
    assert admission.admit(RUN, 0, token, 24.0, 0, 0, True) is Admission.UNAUTHENTICATED
    assert admission.admit(RUN, 0, token, 24.0, good, 0, True) is Admission.UNAUTHENTICATED
    assert admission.admit(RUN ^ 1, 0, token, 5.0, good, 0, True) is Admission.FOREIGN
    assert admission.admit(RUN, 0, token, 5.0, good, 0, True) is Admission.ACCEPTED
    assert admission.admit(RUN, 0, token, 24.0, 0, 0, True) is Admission.UNAUTHENTICATED
    assert admission.admit(RUN, 0, token, 5.0, good, 0, True) is Admission.DUPLICATE  # a replay
    assert (
        admission.foreign_commands,
        admission.unauthenticated_commands,
        admission.duplicate_commands,
    ) == (1, 3, 1)
    assert admission.authenticated and admission.take_conflict()


def test_without_a_key_the_first_echo_wins_as_before():
    admission = CommandAdmission()
    admission.reset(RUN)
    token = admission.published(0)
    assert not admission.authenticated
    assert admission.admit(RUN, 0, token, 24.0, 0, 0, True) is Admission.ACCEPTED
    assert admission.admit(RUN, 0, token, 5.0, 12345, 0, True) is Admission.DUPLICATE
    assert admission.unauthenticated_commands == 0
