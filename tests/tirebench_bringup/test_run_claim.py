"""One run per namespace, without ROS: the claim's order, the host lock, what was heard and what
it means (tirebench_bringup.run_claim, tirebench_bringup.host_lock)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tirebench_bringup.host_lock import HostLock, NamespaceTaken, lock_path
from tirebench_bringup.node_process import wait_until
from tirebench_bringup.run_claim import Claim, ClaimLedger

OWN = Claim(run_id=0x00000000000000AA, claimed_at_ns=2_000, host="bench-pc", pid=10)


def test_the_earlier_claim_comes_first_and_the_run_id_breaks_a_tie():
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


def test_a_claim_reads_back_from_its_text_and_a_damaged_one_is_no_claim():
    assert Claim.from_values(OWN.to_values()) == OWN
    assert Claim.from_line(OWN.to_line()) == OWN
    assert OWN.to_values()["run_id"] == "00000000000000aa"
    assert Claim.from_line("") is None
    assert Claim.from_values({"run_id": "zz", "claimed_at_ns": "1", "host": "h", "pid": "1"}) is None
    assert Claim.from_values({"run_id": "aa"}) is None


def test_the_lock_is_per_domain_and_namespace(tmp_path):
    paths = {
        lock_path(domain, namespace, tmp_path)
        for domain in (5, 6)
        for namespace in ("/tirebench", "/bench2")
    }
    assert len(paths) == 4 and all(p.parent == tmp_path for p in paths)


def test_the_host_lock_has_one_holder_whose_claim_the_loser_reads(tmp_path):
    path = lock_path(7, "/tirebench", tmp_path)
    first = HostLock.take(path, 0x1111, "/tirebench on ROS_DOMAIN_ID=7")
    with pytest.raises(NamespaceTaken) as taken:
        HostLock.take(path, 0x2222, "/tirebench on ROS_DOMAIN_ID=7")
    assert taken.value.holder == first.claim
    assert f"run {0x1111:016x} (launcher pid {os.getpid()}" in str(taken.value)
    assert str(taken.value).endswith("holds /tirebench on ROS_DOMAIN_ID=7")
    first.release()
    second = HostLock.take(path, 0x2222, "/tirebench on ROS_DOMAIN_ID=7")
    assert second.claim.run_id == 0x2222 and second.claim.precedes(Claim.now(0x3333))
    second.release()


HOLDER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from tirebench_bringup.host_lock import HostLock
    HostLock.take(Path(sys.argv[1]), 0x4444, "test")
    print("held", flush=True)
    time.sleep(60)
    """
)


def test_a_holder_killed_with_sigkill_frees_the_namespace(tmp_path: Path):
    path = lock_path(8, "/tirebench", tmp_path)
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        with pytest.raises(NamespaceTaken) as taken:
            HostLock.take(path, 0x5555, "test")
        assert taken.value.holder is not None and taken.value.holder.pid == holder.pid
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(timeout=10)

        def free() -> bool:
            try:
                HostLock.take(path, 0x5555, "test").release()
            except NamespaceTaken:
                return False
            return True

        assert wait_until(free, timeout=5.0)
    finally:
        holder.kill()
        holder.wait()


def test_an_older_claim_holds_the_namespace_a_younger_one_is_ignored():
    ledger = ClaimLedger(OWN)
    younger = Claim(0x0B, 3_000, "other", 20)
    ledger.hear_claim(younger)
    ledger.hear_heartbeat(younger.run_hex, now=1.0)
    ledger.hear_node("plant", younger.run_hex, younger.run_hex, now=1.0)
    assert not ledger.refusal(now=10.0)  # that launch yields: it hears this one's claim
    assert ledger.yielding(now=1.5) == {younger.run_hex}  # its nodes are still there
    assert ledger.yielding(now=3.0) == set()  # no report for 1.5 s: gone
    older = Claim(0x0C, 1_000, "lab-pc", 30)
    ledger.hear_claim(older)
    refusal = ledger.refusal(now=10.0)
    assert refusal.holder == older
    assert refusal.describe().startswith(f"run {older.run_hex} (launcher pid 30 on host lab-pc")
    assert refusal.describe().endswith("holds the namespace")
    ledger.hear_claim(OWN)  # its own claim, heard back: not another run
    assert ledger.holder() == older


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
