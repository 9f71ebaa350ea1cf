"""Output files that are whole or absent: written under a temporary name, renamed when complete.

A full disk (or any write error) halfway through a CSV, a ``.mat`` or a report must not leave a
truncated file under the name a reader trusts: :func:`written_whole` gives the writer a
``.<name>.partial`` path beside the target, renames it over the target only once the writer
returned, removes it otherwise, and names the file in the error (:class:`OutputError`, an
``OSError``, so every caller that handles OSError handles it).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(OSError):
    """An output file could not be written; the message names it, nothing of it is kept."""


@contextmanager
def written_whole(path: Path) -> Iterator[Path]:
    """The temporary path to write ``path`` through (module docstring)."""
    partial = path.with_name(f".{path.name}.partial")
    try:
        yield partial
        os.replace(partial, path)
    except OSError as error:
        partial.unlink(missing_ok=True)
        reason = error.strerror or str(error)
        raise OutputError(
            error.errno or 0, f"{path} could not be written ({reason}); nothing of it is kept"
        ) from error
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
