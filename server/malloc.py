"""glibc malloc settings of the long-lived processes (issue 16, memory).

Seen (``python -m server bench stream --clients 1,8``, /proc/PID/smaps by mapping,
server/bench/smaps.py): the server process's anonymous memory grew 35 -> 61-87 MiB over an N = 8
orbit. Part of that was colour-science imported by the paint baker (since moved to a child,
server/stream/baker.py); what these settings save on their own was not separated (one bench run
each way on the loaded 2-core machine; after both changes the server held 39 MiB anonymous after
N = 8). Two known ways glibc keeps freed memory, two settings, applied with ``mallopt`` at the
start of the process, before its threads:

* ``M_ARENA_MAX`` 2: every thread that allocates under contention gets an arena of its own (up to
  8 a core), each keeping what was freed in it; the encoder threads, the GL thread and uvicorn's
  pool made many (``MALLOC_ARENA_MAX=2`` is the usual setting for servers).
* ``M_MMAP_THRESHOLD`` 256 KiB, fixed: a block that large is mapped on its own and given back to
  the system when freed. glibc's default threshold starts at 128 KiB but rises to the size of the
  largest mapped block freed (up to 32 MiB), so after the first frame every frame buffer (0.7 MB
  interactive, 2.8 MB still at 1280 x 720) came from the arenas and stayed there.

A Linux/glibc no-op elsewhere. ``trim`` gives back free pages at the top and inside the arenas.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_MMAP_THRESHOLD = -3
M_ARENA_MAX = -8
ARENA_MAX = 2
MMAP_THRESHOLD_BYTES = 256 * 1024


def _libc():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None


def tune() -> bool:
    """Apply :data:`ARENA_MAX` and :data:`MMAP_THRESHOLD_BYTES` to this process; True if glibc took them."""
    libc = _libc()
    mallopt = getattr(libc, "mallopt", None)
    if mallopt is None:
        return False
    return bool(mallopt(M_ARENA_MAX, ARENA_MAX)) and bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES))


def trim() -> None:
    """``malloc_trim(0)``: give freed heap pages back to the system."""
    libc = _libc()
    if libc is not None and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)
