"""Chunk decompression: lz4, zstd and none (the compressions MCAP chunks come with).

zstd frames are decompressed by the ``zstandard`` package when it is installed (the ``mcap``
library's own zstd backend), else by the standard library's ``compression.zstd`` (Python 3.14)
or its backport ``backports.zstd`` (in the lock file).
"""

from __future__ import annotations

import importlib.util

import lz4.frame

try:
    from compression import zstd  # type: ignore[import-not-found]  # Python 3.14
except ImportError:
    from backports import zstd

from .errors import BagError

#: Whether ``zstandard`` is installed: it decompresses zstd chunks, and the ``mcap`` writer
#: compresses with it (no zstd chunks can be written without it).
ZSTANDARD_INSTALLED = importlib.util.find_spec("zstandard") is not None
if ZSTANDARD_INSTALLED:
    import zstandard


def _zstd_decompress(data: bytes, size: int) -> bytes:
    if ZSTANDARD_INSTALLED:
        decompressed: bytes = zstandard.decompress(data, size)
        return decompressed
    decompressed = zstd.decompress(data)
    return decompressed


def decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    """A chunk's records, decompressed.

    Raises:
        BagError: unknown compression.
    """
    if compression == "":
        return bytes(data)
    if compression == "lz4":
        decompressed: bytes = lz4.frame.decompress(data)  # lz4 has no types
        return decompressed
    if compression == "zstd":
        return _zstd_decompress(bytes(data), size)
    raise BagError(f"chunk compression {compression!r} is not supported (lz4, zstd, none are)")
