"""Where a benchmark's CPU goes: CPU seconds per process group over an interval, from ``/proc``.

On a machine without a GPU every frame the page shows costs CPU twice: the render process draws
it (llvmpipe) and encodes it, the browser decodes and composites it (Chromium's software path,
SwiftShader for WebGL). A page's frame rate on such a machine is bounded by the cores over the sum
of those costs, whatever either side does alone: ``ceiling_fps = cores * 1000 / sum(ms per frame)``;
a remote user's browser runs on their own machine, so the server's share alone bounds what they
get (``server_ceiling_fps``).
:class:`CpuAccount` measures the terms during a drag, so the bench can say which side a frame's
rate is spent on and how far the machine is from a target (``python -m server bench page``).

Groups: ``server`` (the serving process), ``server children`` (its render process, bake process,
upload workers: every live descendant), ``browser`` (Chromium's processes, descendants of the
bench), ``driver`` (the bench's own Python and Playwright's Node driver: the synthetic user, no
cost of the product) and ``other`` (the rest of the machine, from ``/proc/stat``: other jobs).
A process that exits inside the interval takes its CPU with it (Linux charges a reaped child to
its parent's ``cutime`` only), so short-lived children are under-counted, never over-counted.
Linux only, like the rest of the bench's process figures (server/bench/stream.py).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

CLK_TCK = os.sysconf("SC_CLK_TCK")
GROUPS = ("server", "server children", "browser", "driver", "other")


def descendants(pid: int) -> list[int]:
    """``pid`` and every live descendant, from /proc/<pid>/task/*/children."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                todo.extend(int(c) for c in (task / "children").read_text().split())
            except OSError:
                pass
    return out


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of ``pid`` (all its threads); 0 for a process gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def machine_busy_s() -> float:
    """CPU seconds every core has spent busy since boot (/proc/stat: all but idle and iowait)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
    return (sum(fields[:8]) - idle) / CLK_TCK  # guest time is already in user


def _is_browser(pid: int) -> bool:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0]
    except OSError:
        return False
    return b"chrom" in os.path.basename(cmd)


@dataclass(frozen=True)
class Snapshot:
    t: float
    cpu_s: dict[str, float]


class CpuAccount:
    """CPU seconds by group between snapshots. ``server_pid``: the serving process (its tree is
    the product's server side); the bench's own process tree holds the browser and the driver."""

    def __init__(self, server_pid: int, bench_pid: int | None = None):
        self.server_pid = server_pid
        self.bench_pid = os.getpid() if bench_pid is None else bench_pid

    def snapshot(self) -> Snapshot:
        server_tree = set(descendants(self.server_pid))
        cpu = dict.fromkeys(GROUPS, 0.0)
        cpu["server"] = process_cpu_s(self.server_pid)
        cpu["server children"] = sum(process_cpu_s(p) for p in server_tree if p != self.server_pid)
        for p in descendants(self.bench_pid):
            if p in server_tree:
                continue
            cpu["browser" if _is_browser(p) else "driver"] += process_cpu_s(p)
        cpu["other"] = machine_busy_s()  # the machine's total here; the difference is taken in `between`
        return Snapshot(time.perf_counter(), cpu)

    @staticmethod
    def between(a: Snapshot, b: Snapshot, frames: int, cores: int | None = None) -> dict:
        """The interval ``a`` -> ``b`` that showed ``frames`` frames: CPU ms per frame by group,
        cores busy by group, and the frame-rate ceiling the machine allows for the product's cost
        per frame (server, its children, the browser: the driver and other jobs left out)."""
        cores = cores or os.cpu_count() or 1
        wall = max(b.t - a.t, 1e-9)
        d = {g: max(b.cpu_s[g] - a.cpu_s[g], 0.0) for g in GROUPS}
        ours = sum(d[g] for g in GROUPS if g != "other")
        d["other"] = max(d["other"] - ours, 0.0)  # the machine's busy time less the bench's processes
        n = max(frames, 1)
        server_ms = 1000.0 * (d["server"] + d["server children"]) / n
        product_ms = server_ms + 1000.0 * d["browser"] / n
        return {
            "seconds": wall,
            "frames": frames,
            "cpu_ms_per_frame": {g: 1000.0 * d[g] / n for g in GROUPS},
            "cores_busy": {g: d[g] / wall for g in GROUPS},
            "product_cpu_ms_per_frame": product_ms,
            "ceiling_fps": cores * 1000.0 / product_ms if product_ms > 0 else None,
            # the browser on the user's own machine (a remote user's case): the server's cores to itself
            "server_ceiling_fps": cores * 1000.0 / server_ms if server_ms > 0 else None,
            "cores": cores,
        }
