"""An optional per-frame timing trace of the streaming core (issue 16: where a still frame's time goes).

With ``Settings.frame_trace_path`` (``CLEARCOAT_FRAME_TRACE_PATH``) set, the server appends one
JSON object a line to that file:

* ``{"kind": "state", "session", "seq", "version", "interacting", "t_ms"}`` when a state message
  has been merged (``server/api/stream.py``);
* ``{"kind": "frame", "session", "frame_id", "tier", "version", "seq", "claim_ms", "render_end_ms",
  "encode_start_ms", "sent_ms", "render_ms", "encode_ms", "bytes", "width", "height"}`` when a
  frame has been handed to the socket (``server/stream/scheduler.py``).

Every ``*_ms`` ending in ``t_ms`` / ``claim_ms`` / ``..._end_ms`` / ``sent_ms`` is Unix time in
milliseconds (``time.time()``), the clock the page's ``performance.timeOrigin + performance.now()``
also reads on the same machine, so ``python -m server bench page`` joins the two by ``frame_id``.
Off (the default) it costs one attribute test per frame.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any


def now_ms() -> float:
    """Unix time, milliseconds."""
    return time.time() * 1e3


class FrameTrace:
    """Appends JSON lines to ``path``; ``path`` None: :meth:`event` does nothing."""

    def __init__(self, path: Path | None):
        self.path = path
        self._lock = threading.Lock()

    @property
    def enabled(self) -> bool:
        return self.path is not None

    def event(self, kind: str, **fields: Any) -> None:
        if self.path is None:
            return
        line = json.dumps({"kind": kind, **fields}) + "\n"
        with self._lock, open(self.path, "a") as f:
            f.write(line)


def read_trace(path: Path) -> list[dict[str, Any]]:
    """The events of a trace file, in the order written (a torn last line is skipped)."""
    out = []
    for line in Path(path).read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out
