"""A process's PSS broken down by mapping, from ``/proc/PID/smaps`` (issue 16, memory).

``smaps_rollup`` gives one PSS figure a process; this groups the mappings so that a figure says
what holds the memory: the shared libraries' pages (Mesa's llvmpipe and LLVM, numpy, scipy, the
interpreter), the main heap (``[heap]``, glibc's brk arena), anonymous memory (glibc's thread
arenas and large ``malloc`` blocks, which is where llvmpipe keeps textures, buffers and render
targets, NumPy its arrays and Python its objects), and executable anonymous mappings (code
llvmpipe's JIT compiled for its shader variants). Linux only; a process that is gone gives {}.
"""

from __future__ import annotations

import re
from pathlib import Path

#: (category, pattern on the mapping's path) in order, the first match wins.
LIBRARIES = (
    ("llvm", re.compile(r"libLLVM")),
    ("mesa", re.compile(r"libgallium|_dri\.so|libEGL|libGL|libglapi|libgbm|libdrm|mesa")),
    ("python", re.compile(r"libpython|/python3(\.\d+)?$")),
    ("numpy", re.compile(r"/numpy(\.libs)?/|libopenblas|libscipy_openblas|libgfortran")),
    ("scipy", re.compile(r"/scipy(\.libs)?/")),
    ("other libraries", re.compile(r"\.so(\.[\d.]+)?$|\.so[^/]*$")),
)
_HEADER = re.compile(r"^([0-9a-f]+)-([0-9a-f]+) (\S{4}) \S+ \S+ \d+\s*(.*)$")


def _category(path: str, perms: str) -> str:
    if path == "[heap]":
        return "heap"
    if path.startswith("[stack") or path in ("[vvar]", "[vdso]", "[vsyscall]"):
        return "stack and kernel"
    if not path or path.startswith("[anon"):
        return "anon executable (JIT)" if "x" in perms else "anon"
    for name, pattern in LIBRARIES:
        if pattern.search(path):
            return name
    return "other files"


def pss_breakdown_mb(pid: int) -> dict[str, float]:
    """PSS (MiB) of process ``pid`` by kind of mapping (categories: :data:`LIBRARIES`, 'heap',
    'anon', 'anon executable (JIT)', 'other files', 'stack and kernel'), largest first."""
    try:
        text = Path(f"/proc/{pid}/smaps").read_text()
    except OSError:
        return {}
    out: dict[str, float] = {}
    category = "anon"
    for line in text.splitlines():
        header = _HEADER.match(line)
        if header is not None:
            category = _category(header.group(4).strip(), header.group(3))
        elif line.startswith("Pss:"):
            out[category] = out.get(category, 0.0) + int(line.split()[1]) / 1024.0
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))
