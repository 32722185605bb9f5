"""The paint baker: bakes out of the server process at the lowest priority, a session's first.

Why (server/stream/baker.py): on a thread of the server process a bake held the GIL, and the first
drags of a page opened on cold caches got 11 frames/s against 16-17 once the swatches' bakes were
done (python -m server bench page --cold-caches, quiet 2-core machine).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

from server.stream.baker import BakeProcess, PaintBaker


def _record(path: str) -> None:  # runs in the bake process: its pid and niceness
    Path(path).write_text(f"{os.getpid()} {os.nice(0)} {os.environ.get('OMP_NUM_THREADS')}")


def test_bakes_run_in_a_separate_process_at_the_lowest_priority_and_it_exits_when_idle(tmp_path):
    process = BakeProcess(idle_s=0.3, target=_record)
    try:
        out = tmp_path / "bake.txt"
        process(str(out))
        pid, nice, threads = out.read_text().split()
        assert int(pid) != os.getpid()
        assert int(nice) == 19
        assert threads == "1"
        process(str(out))  # the same process again while it is up
        assert out.read_text().split()[0] == pid and process.started == 1
        deadline = time.monotonic() + 10.0
        while process.running and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not process.running  # gone after idle_s without a bake
        process(str(out))  # and started again for the next one
        assert process.started == 2 and out.read_text().split()[0] != pid
    finally:
        process.close()


class _Gate:
    """A fake bake that waits for the test before each paint, recording the order."""

    def __init__(self):
        self.order: list[str] = []
        self.release = threading.Semaphore(0)
        self.started = threading.Event()

    def bake(self, paint: str) -> None:
        self.started.set()
        self.release.acquire(timeout=10)
        self.order.append(paint)


def test_a_bake_a_session_waits_for_goes_before_queued_swatch_bakes():
    gate = _Gate()
    baked: set[str] = set()
    baker = PaintBaker(lambda pid: pid, lambda p: p in baked, gate.bake)
    try:
        first = baker.request("swatch-0", background=True)
        assert gate.started.wait(5)  # swatch-0 is running; the rest queue behind it
        futures = [baker.request(f"swatch-{k}", background=True) for k in (1, 2, 3)]
        switched = baker.request("switched")  # a session's paint switch
        promoted = baker.request("swatch-3")  # a session now waits for a queued swatch paint
        assert promoted is futures[2]
        for _ in range(5):
            gate.release.release()
        for f in (first, switched, *futures):
            f.result(timeout=10)
        assert gate.order == ["swatch-0", "switched", "swatch-3", "swatch-1", "swatch-2"]
        assert baker.baking() == []
    finally:
        baker.close()


def test_a_paint_edited_while_its_bake_is_queued_is_baked_with_its_new_content():
    gate = _Gate()
    content = {"a": "a-v1", "b": "b-v1"}
    baker = PaintBaker(lambda pid: content[pid], lambda p: False, gate.bake)
    try:
        running = baker.request("a")
        assert gate.started.wait(5)
        queued = baker.request("b")
        content["b"] = "b-v2"
        calls = []
        assert baker.request("b", lambda: calls.append("done")) is queued
        gate.release.release()
        gate.release.release()
        running.result(timeout=10)
        queued.result(timeout=10)
        assert gate.order == ["a-v1", "b-v2"]
        assert calls == ["done"]
    finally:
        baker.close()


def test_the_bake_process_exits_when_the_server_is_killed_without_its_shutdown(tmp_path):
    import signal
    import subprocess
    import sys

    out = tmp_path / "bake.txt"
    script = (
        "import sys, time\n"
        "from server.stream.baker import BakeProcess\n"
        "from tests.stream.test_baker import _record\n"
        f"BakeProcess(idle_s=600, target=_record)({str(out)!r})\n"
        "print('baked', flush=True)\n"
        "time.sleep(600)\n"
    )
    server = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert server.stdout.readline().strip() == "baked"
        child = int(out.read_text().split()[0])
        os.kill(child, 0)  # up while its parent is
        server.send_signal(signal.SIGKILL)
        server.wait(10)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            try:
                os.kill(child, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            os.kill(child, signal.SIGKILL)
            raise AssertionError("the bake process outlived its killed parent by 10 s")
    finally:
        server.kill()
