"""Recovery that verifies before it replaces, keeps the original, and leaves nothing after a kill.

``tirebench recover`` writes the new bag in a scratch directory, reads it back through the
reader every tool uses and compares it with what it wrote before it reports success or moves
anything; ``--in-place`` keeps the original directory at ``<bag>.original``.  A SIGKILL at any
moment leaves the original whole (at the bag's path, or at ``<bag>.original`` beside a complete
recovered bag) and no scratch directory: the guard process of :mod:`tirebench_bag.staging`
removes it and undoes a half-made swap.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tirebench_bag import BagError, BagWriter, load_bag, recovery
from tirebench_bag.staging import SCRATCH_PREFIX
from tirebench_bringup import recover

TIMEOUT = 60.0  # s: generous for a loaded 2-core machine; every wait ends when its condition holds


def wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)  # a poll interval, not a synchronisation


def files_of(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def scratch_in(directory: Path) -> list[Path]:
    return sorted(directory.glob(SCRATCH_PREFIX + "*"))


def cut_short(bag: Path, target: Path) -> Path:
    """A copy of ``bag`` as a killed recorder leaves it: no metadata.yaml, the file cut."""
    target.mkdir()
    source = next(bag.glob("*.mcap"))
    data = source.read_bytes()
    (target / f"{target.name}_0.mcap").write_bytes(data[: len(data) * 3 // 4])
    return target


class CorruptingWriter(BagWriter):
    """A writer that changes one byte of the 10th message (what the read-back check is for)."""

    def write(self, topic_id, data, log_time, publish_time=None, sequence=0):
        self.written_here = getattr(self, "written_here", 0) + 1
        if self.written_here == 10:
            data = bytes([data[0] ^ 1]) + bytes(data[1:])
        super().write(topic_id, data, log_time, publish_time, sequence)


def test_a_recovery_that_does_not_read_back_as_written_replaces_nothing(
    synthetic_bag, tmp_path, monkeypatch, capsys
):
    killed = cut_short(synthetic_bag("full", steps=400), tmp_path / "killed")
    before = files_of(killed)
    monkeypatch.setattr(recovery, "BagWriter", CorruptingWriter)
    assert recover.main([str(killed)]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and "does not read back as written" in error
    assert "times, sequence numbers or bytes differ" in error
    assert recover.main([str(killed), "--in-place"]) == 2
    assert "nothing was replaced" in capsys.readouterr().err
    assert files_of(killed) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full", "killed"]  # no output, scratch


def test_in_place_always_keeps_the_original_under_the_name_it_prints(
    synthetic_bag, tmp_path, capsys
):
    full = synthetic_bag("full", steps=400)
    killed = cut_short(full, tmp_path / "killed")
    before = files_of(killed)
    (tmp_path / "killed.original").mkdir()  # taken: the next free name is used
    assert recover.main([str(killed), "--in-place"]) == 0
    printed = capsys.readouterr().out
    kept = tmp_path / "killed.original-2"
    assert f"the original bag, as it was, is kept in {kept}" in printed
    assert "read back:" in printed and files_of(kept) == before
    assert load_bag(killed).complete
    # A complete, undamaged bag too: the original stays beside the copy.
    assert recover.main([str(full), "--in-place"]) == 0
    assert (full.parent / "full.original").is_dir() and load_bag(full).complete
    assert not scratch_in(tmp_path) and not scratch_in(full.parent)


def recover_process(bag: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "tirebench_bringup.recover", str(bag), "--in-place"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def original_is_whole(bag: Path, before: dict[str, bytes]) -> str:
    """Where the original is after a kill: at the bag's path (nothing replaced), or beside a
    complete recovered bag."""
    kept = bag.with_name(bag.name + ".original")
    if kept.exists():
        assert files_of(kept) == before
        assert load_bag(bag).complete
        return "replaced"
    assert files_of(bag) == before
    return "untouched"


@pytest.mark.parametrize("moment", ["scratch", "staged", "random"])
def test_sigkill_during_in_place_recovery_leaves_the_original_and_no_scratch(
    synthetic_bag, tmp_path, moment
):
    bag = cut_short(synthetic_bag("full", steps=3000, chunk_size=20_000), tmp_path / "bag")
    before = files_of(bag)
    process = recover_process(bag)
    try:
        if moment == "scratch":  # reading the original
            wait_for(lambda: scratch_in(tmp_path), "the scratch directory")
        elif moment == "staged":  # the new bag written: being read back
            wait_for(
                lambda: any((s / "bag" / "metadata.yaml").exists() for s in scratch_in(tmp_path)),
                "the staged bag",
            )
        else:
            time.sleep(random.Random(30).uniform(0.3, 2.0))  # a moment of its own
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait()
    wait_for(lambda: not scratch_in(tmp_path), "the guard to remove the scratch directory")
    original_is_whole(bag, before)


def test_a_kill_between_the_two_renames_puts_the_original_back(tmp_path):
    """The one moment the bag's path is empty — the original moved away, the new bag not yet in
    place: the guard renames the original back."""
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"original")
    script = (
        "import os, signal, sys; from pathlib import Path; "
        "from tirebench_bag.staging import Staging; "
        "bag = Path(sys.argv[1]); staging = Staging(bag, bag.with_name('bag.original')); "
        "staging.staged.mkdir(); (staging.staged / 'bag_0.mcap').write_bytes(b'new'); "
        "os.rename(bag, staging.keep); os.kill(os.getpid(), signal.SIGKILL)"
    )
    process = subprocess.run([sys.executable, "-c", script, str(bag)], check=False)
    assert process.returncode == -signal.SIGKILL
    wait_for(lambda: not scratch_in(tmp_path), "the guard")
    assert files_of(bag) == {"bag_0.mcap": b"original"}
    assert not (tmp_path / "bag.original").exists()


def test_the_guard_survives_a_signal_to_the_owners_process_group(tmp_path):
    """SIGKILL to the whole process group of the owner: the guard, in a session of its own,
    still removes the scratch directory."""
    script = (
        "import os, signal, sys, time; from pathlib import Path; "
        "from tirebench_bag.staging import Staging; "
        "staging = Staging(Path(sys.argv[1]) / 'out'); staging.staged.mkdir(); "
        "print('staged', flush=True); time.sleep(60)"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", script, str(tmp_path)],
        stdout=subprocess.PIPE,
        start_new_session=True,
    )
    assert process.stdout is not None and process.stdout.readline() == b"staged\n"
    assert scratch_in(tmp_path)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    wait_for(lambda: not scratch_in(tmp_path), "the guard")
    assert not (tmp_path / "out").exists()


def test_a_scratch_directory_that_cannot_be_made_is_one_line(tmp_path):
    from tirebench_bag.staging import Staging

    with pytest.raises(BagError, match="cannot create a scratch directory in .*No such file"):
        Staging(tmp_path / "missing" / "bag")
