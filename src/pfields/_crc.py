"""CRC-32 (zip's, ``zlib.crc32``'s): ISA-L's when ``isal`` is installed, else zlib's.

Every read of a field file checks the CRC-32 of each member it reads (a stored member's
bytes are checked as they are read, [`pfields.io`][pfields.io]); that pass is the floor of
reading. zlib's table-driven CRC runs at about 2 GB/s on the project's machine (16–20 ms of
CPU for the 39 MiB of a pair of float64 1024×768 fields); ISA-L's, with carry-less
multiplication (``isal.isal_zlib.crc32``, in ``pip install "pfields[fast]"``), at about
9 GB/s. Both compute the same polynomial with the same conventions: the same numbers for
every buffer and start value (tested). Both release the GIL while they run, so reads in
threads overlap.

The implementation is chosen once, on the first call (``import pfields`` does not import
``isal``); ``PFIELDS_CRC=zlib`` selects zlib's (read at that first call).
"""

from __future__ import annotations

import functools
import os
import zlib
from collections.abc import Callable

__all__ = ["ENV", "crc32", "implementation"]

#: ``PFIELDS_CRC=zlib`` selects ``zlib.crc32`` even when ``isal`` is installed.
ENV = "PFIELDS_CRC"

Crc = Callable[[bytes | bytearray | memoryview, int], int]


@functools.cache
def implementation() -> Crc:
    """``isal.isal_zlib.crc32`` when it imports (and ``PFIELDS_CRC`` is not ``zlib``)."""
    if os.environ.get(ENV, "").strip().lower() != "zlib":
        try:
            from isal.isal_zlib import crc32 as fast
        except Exception:  # ImportError, or a broken build: zlib's is the same CRC
            pass
        else:
            return fast
    return zlib.crc32


def crc32(data: bytes | bytearray | memoryview, value: int = 0) -> int:
    """The CRC-32 of ``data`` continued from ``value`` (as ``zlib.crc32(data, value)``)."""
    return implementation()(data, value)
