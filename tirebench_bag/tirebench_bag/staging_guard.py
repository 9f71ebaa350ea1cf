"""The guard of a staging directory: run as a script by :mod:`.staging`, the standard library only.

``python -I staging_guard.py SCRATCH TARGET KEEP`` creates the directory ``SCRATCH``, prints
``ready`` and reads its standard input to the end.  Its owner writes ``done`` there once it has
finished with the scratch directory.  Standard input ending without ``done`` means the owner died
(SIGKILL, a crash): then the guard undoes a half-made swap — ``TARGET`` missing while ``KEEP``
(where the owner moves the original to) exists: ``KEEP`` goes back to ``TARGET`` — and removes
``SCRATCH`` with what it holds.  The guard runs in a session of its own, so a signal to the owner's
process group does not stop it.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
from pathlib import Path

DONE = b"done\n"
READY = "ready\n"


def clean_up(scratch: Path, target: Path, keep: Path | None) -> None:
    """What a dead owner left: the original back in its place, the scratch directory gone."""
    if keep is not None and not os.path.lexists(target) and keep.is_dir():
        os.rename(keep, target)
    shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str]) -> int:
    scratch, target = Path(argv[1]), Path(argv[2])
    keep = Path(argv[3]) if len(argv) > 3 and argv[3] else None
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the owner's Ctrl-C is the owner's
    try:
        scratch.mkdir(mode=0o700)
    except OSError as error:
        sys.stdout.write(f"{error.strerror or error}\n")
        return 1
    sys.stdout.write(READY)
    sys.stdout.flush()
    said = sys.stdin.buffer.read()
    if said.endswith(DONE):
        shutil.rmtree(scratch, ignore_errors=True)  # normally gone already
        return 0
    clean_up(scratch, target, keep)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
