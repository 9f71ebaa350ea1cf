"""One run per namespace, without ROS: the claims' order, this host's claim files, what was heard
and what it means (tirebench_bringup.run_claim, tirebench_bringup.host_claims)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from tirebench_bringup.host_claims import HostClaims, claims_dir
from tirebench_bringup.node_process import wait_until
from tirebench_bringup.run_claim import Claim, ClaimLedger, process_start_ns

OWN = Claim(run_id=0x00000000000000AA, started_ns=2_000, host="bench-pc", pid=10)


def test_the_earlier_launch_comes_first_and_the_run_id_breaks_a_tie():
    earlier = Claim(0xFFFF, 1_999, "other", 11)
    later = Claim(0x0001, 2_001, "other", 12)
    same_time_lower_id = Claim(0x00A0, 2_000, "other", 13)
    assert earlier.precedes(OWN) and not OWN.precedes(earlier)
    assert OWN.precedes(later) and not later.precedes(OWN)
    # Both sides of a tie compute the same order: the lower run id.
    assert same_time_lower_id.precedes(OWN) and not OWN.precedes(same_time_lower_id)
    assert sorted([later, OWN, earlier, same_time_lower_id], key=lambda c: c.order) == [
        earlier,
        same_time_lower_id,
        OWN,
        later,
    ]


def test_a_claim_carries_the_start_of_its_process():
    # This test process started before the test ran, and after the machine booted.
    started = process_start_ns()
    assert started <= time.time_ns()
    child = subprocess.run(
        [
            sys.executable,
            "-c",
            "from tirebench_bringup.run_claim import process_start_ns as p;print(p())",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert started < int(child.stdout) <= time.time_ns()
    claim = Claim.of_this_process(0x77)
    assert (claim.started_ns, claim.pid, claim.running) == (started, os.getpid(), False)


def test_a_claim_reads_back_from_its_text_and_a_damaged_one_is_no_claim():
    running = OWN.as_running()
    for claim in (OWN, running):
        assert Claim.from_values(claim.to_values()) == claim
        assert Claim.from_line(claim.to_line()) == claim
    assert OWN.to_values()["run_id"] == "00000000000000aa"
    assert "(running; launcher pid 10 on host bench-pc, started " in running.describe()
    assert Claim.from_line("") is None
    values = OWN.to_values()
    assert Claim.from_values({**values, "run_id": "zz"}) is None
    assert Claim.from_values({**values, "state": "runnin"}) is None  # a write caught half done
    assert Claim.from_values({"run_id": "aa"}) is None


def test_the_claims_are_per_domain_and_namespace(tmp_path):
    paths = {
        claims_dir(domain, namespace, tmp_path)
        for domain in (5, 6)
        for namespace in ("/tirebench", "/bench2")
    }
    assert len(paths) == 4 and all(p.parent == tmp_path / "claims" for p in paths)


def test_each_launch_sees_the_others_claims_and_its_state(tmp_path):
    directory = claims_dir(7, "/tirebench", tmp_path)
    first = HostClaims(directory, Claim(0x1111, 1_000, "vm", 1))
    second = HostClaims(directory, Claim(0x2222, 2_000, "vm", 2))
    assert first.others() == [second.own] and second.others() == [first.own]
    first.mark_running()
    assert second.others() == [Claim(0x1111, 1_000, "vm", 1, running=True)]
    first.release()
    assert second.others() == [] and not first.path.exists()
    second.release()
    assert list(directory.iterdir()) == []


HOLDER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from tirebench_bringup.host_claims import HostClaims
    from tirebench_bringup.run_claim import Claim
    held = HostClaims(Path(sys.argv[1]), Claim.of_this_process(0x4444))
    print("held", flush=True)
    time.sleep(60)
    """
)


def test_the_claim_of_a_launch_killed_with_sigkill_is_gone(tmp_path: Path):
    directory = claims_dir(8, "/tirebench", tmp_path)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(directory)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        own = HostClaims(directory, Claim.of_this_process(0x5555))
        (theirs,) = own.others()
        assert (theirs.run_id, theirs.pid) == (0x4444, holder.pid)
        # By start time, not by who claimed first: this process started before its child.
        assert own.own.precedes(theirs)
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(timeout=10)
        assert wait_until(lambda: own.others() == [], timeout=5.0)
        assert [p.name for p in directory.glob("*.claim")] == [own.path.name]
        own.release()
    finally:
        holder.kill()
        holder.wait()


def test_an_older_or_running_claim_holds_the_namespace_a_younger_one_is_ignored():
    ledger = ClaimLedger(OWN)
    younger = Claim(0x0B, 3_000, "other", 20)
    ledger.hear_claim(younger)
    ledger.hear_heartbeat(younger.run_hex, now=1.0)
    ledger.hear_node("plant", younger.run_hex, younger.run_hex, now=1.0)
    assert not ledger.refusal(now=10.0)  # that launch gives way: it hears this one's claim
    assert ledger.yielding(now=1.5) == {younger.run_hex}  # its nodes are still there
    assert ledger.yielding(now=3.0) == set()  # no report for 1.5 s: gone
    # Younger, but past its last check (it never heard this one): it runs, this one refuses.
    ledger.hear_claim(younger.as_running())
    assert ledger.refusal(now=10.0).holder == younger.as_running()
    older = Claim(0x0C, 1_000, "lab-pc", 30)
    ledger.hear_claim(older)
    assert ledger.holder() == younger.as_running()  # the running one holds it (older gives way)
    starting = ClaimLedger(OWN)
    for claim in (younger, Claim(0x0D, 1_500, "lab-pc", 31), older, OWN):  # OWN: heard back
        starting.hear_claim(claim)
    assert starting.holder() == older  # the oldest of those that started before this one
    refusal = starting.refusal(now=10.0)
    assert refusal.describe().startswith(f"run {older.run_hex} (starting; launcher pid 30 on")


def test_a_run_heard_running_without_its_claim_is_judged_after_the_grace():
    ledger = ClaimLedger(OWN, claim_grace=1.0)
    ledger.hear_node("plant", "00000000000000dd", "00000000000000dd", now=5.0)
    assert not ledger.refusal(now=5.5) and ledger.settled_by() == 6.0
    refusal = ledger.refusal(now=6.0)
    assert refusal.runs == {"00000000000000dd"}
    assert refusal.nodes == {
        "/tirebench/plant": "lifeline of run 00000000000000dd, running run 00000000000000dd"
    }
    # Its claim arrives in time: judged by the claim instead.
    later = ClaimLedger(OWN, claim_grace=1.0)
    later.hear_heartbeat("00000000000000dd", now=5.0)
    later.hear_claim(Claim(0xDD, 9_000, "other", 40))
    assert not later.refusal(now=7.0)


def test_nodes_started_by_hand_refuse_unless_attached_and_own_nodes_never_do():
    ledger = ClaimLedger(OWN)
    ledger.hear_node("controller", OWN.run_hex, OWN.run_hex, now=1.0)
    ledger.hear_heartbeat(OWN.run_hex, now=1.0)
    assert not ledger.refusal(now=9.0) and not ledger.running
    ledger.hear_node("plant", "", "0000000000000000", now=1.0)
    assert ledger.refusal(now=1.0).nodes == {"/tirebench/plant": "started by hand, no lifeline"}
    assert not ledger.refusal(now=1.0, attach=True)
