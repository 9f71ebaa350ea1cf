"""A bag directory written aside and put in place whole, with nothing left behind by a kill.

:class:`Staging` gives a directory to write a new bag into (:attr:`Staging.staged`, inside a
scratch directory beside the target, so that moving it is one ``rename``) and puts it in place
with :meth:`Staging.commit`: the target's original directory, if any, is renamed to ``keep``
first, then the new one to the target.  Each step is one rename, so at every moment the original
is whole at the target or at ``keep``.

The scratch directory belongs to a guard process (:mod:`.staging_guard`) that creates it and
outlives a killed owner: when the owner dies before it is done, the guard undoes a half-made
swap (the original back to the target) and removes the scratch directory.  So neither a
SIGKILL nor a crash leaves a scratch directory or a missing bag behind; only the loss of the
machine itself can (then the scratch directory, ``.tirebench-recover-*``, holds only a copy).
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path
from types import TracebackType

from .errors import BagError
from .staging_guard import DONE, READY

GUARD = Path(__file__).with_name("staging_guard.py")
SCRATCH_PREFIX = ".tirebench-recover-"


def free_name(path: Path, suffix: str) -> Path:
    """``<path><suffix>``, or ``<path><suffix>-2``, ``-3``, …: the first name that is not taken."""
    candidate = path.with_name(path.name + suffix)
    number = 2
    while os.path.lexists(candidate):
        candidate = path.with_name(f"{path.name}{suffix}-{number}")
        number += 1
    return candidate


class Staging:
    """A scratch directory beside ``target`` (module docstring); a context manager.

    Args:
        target: where the new directory goes.
        keep: where :meth:`commit` moves ``target``'s original directory (None: ``target``
            must not exist, or be an empty directory).

    Raises:
        BagError: the scratch directory cannot be created (the message says why).
    """

    def __init__(self, target: Path, keep: Path | None = None) -> None:
        self.target = target
        self.keep = keep
        self.scratch = target.parent / (
            f"{SCRATCH_PREFIX}{target.name}-{os.getpid()}-{secrets.token_hex(4)}"
        )
        self.committed = False
        self._guard = subprocess.Popen(
            [sys.executable, "-I", str(GUARD), str(self.scratch), str(target), str(keep or "")],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            start_new_session=True,  # a signal to the owner's process group leaves it running
        )
        assert self._guard.stdout is not None
        answer = self._guard.stdout.readline().decode(errors="replace")
        if answer != READY:
            self._guard.wait()
            raise BagError(
                f"cannot create a scratch directory in {target.parent}: "
                f"{answer.strip() or 'its guard process did not start'}"
            )

    @property
    def staged(self) -> Path:
        """The directory to write into (named as the target, so its files get the right names)."""
        return self.scratch / self.target.name

    def commit(self) -> None:
        """Put :attr:`staged` in place: the original to ``keep`` (if given), then the new
        directory to the target; a failed second step puts the original back."""
        if self.keep is not None:
            os.rename(self.target, self.keep)
        try:
            os.rename(self.staged, self.target)
        except OSError:
            if self.keep is not None:
                os.rename(self.keep, self.target)
            raise
        self.committed = True

    def close(self) -> None:
        """Remove the scratch directory (what it still holds) and let the guard go."""
        shutil.rmtree(self.scratch, ignore_errors=True)
        guard = self._guard
        if guard.stdin is not None and not guard.stdin.closed:
            try:
                guard.stdin.write(DONE)
                guard.stdin.close()
            except OSError:
                pass  # the guard is gone: nothing left for it to do
        if guard.stdout is not None:
            guard.stdout.close()
        try:
            guard.wait(timeout=60)
        except subprocess.TimeoutExpired:
            pass  # it ends on its own once it has read its input

    def __enter__(self) -> Staging:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()
