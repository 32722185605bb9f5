"""server/malloc.py: the settings take (glibc) and large blocks go back to the system when freed:
with the fixed 256 KiB threshold a freed 3 MB buffer leaves no resident trace, where glibc's
rising default threshold would keep later ones in the heap (measured: server process anonymous
memory 35 -> 87 MiB over an N = 8 orbit before)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

_CODE = """
from server import malloc
ok = malloc.tune()
def rss_kb():
    return int(next(l for l in open('/proc/self/status') if l.startswith('VmRSS')).split()[1])
import ctypes
libc = ctypes.CDLL('libc.so.6'); libc.malloc.restype = ctypes.c_void_p; libc.free.argtypes = [ctypes.c_void_p]
size = 3 * 1024 * 1024
for _ in range(3):  # the default threshold would rise to 3 MB after the first free
    p = libc.malloc(size); ctypes.memset(p, 1, size); libc.free(p)
base = rss_kb()
p = libc.malloc(size); ctypes.memset(p, 1, size); held = rss_kb(); libc.free(p)
print(ok, held - base, rss_kb() - base)
"""


def test_a_freed_frame_sized_block_goes_back_to_the_system():
    out = subprocess.run([sys.executable, "-c", _CODE], cwd=REPO, capture_output=True, text=True, timeout=60, check=True)
    ok, held_kb, after_kb = out.stdout.split()
    assert ok == "True"
    assert int(held_kb) > 2500  # the 3 MB block was resident while held
    assert int(after_kb) < 500  # and is gone once freed (measured 0-8 kB)
