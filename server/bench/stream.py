"""``python -m server bench stream``: N websocket clients orbit the car at 60 Hz; what each one gets.

The server runs as its own process (``python -m server serve``) so that its CPU time and memory
are read from ``/proc/<pid>`` apart from the clients'. For each N (default 1, 2, 4, 8):

* N sessions at the display size (default 1280x720, the built-in car, the full model), each
  connected, warmed up with its first still frame;
* every client sends a camera state at 60 Hz with ``interacting: true`` for ``--duration`` s and
  acknowledges each frame as it arrives (a well-behaved browser);
* reported per client: delivered frames per second, input-to-frame latency (arrival of a frame
  minus the send time of the newest input it shows, from the header's ``client_seq``), p50 and
  p95, bytes per frame; then one last input with ``interacting: false`` and the time until the
  still frame of it arrives;
* server CPU (share of one core, over the orbit) and peak resident memory.

Prints a table and writes ``docs/results/bench_stream.json`` naming the machine.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from server.bench.cpu import descendants, process_cpu_s
from server.bench.smaps import pss_breakdown_mb

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO_ROOT / "docs" / "results" / "bench_stream.json"
#: The orbit: 60 state messages per second (a browser's requestAnimationFrame), 90 deg/s.
INPUT_HZ = 60.0
ORBIT_DEG_PER_S = 90.0
#: How long a client waits for the still frame after its last input before reporting none.
STILL_TIMEOUT_S = 60.0
#: Seconds after the server settled (or an N's last frame) before memory is read.
IDLE_SETTLE_S = 2.0


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("stream", help="N websocket clients orbit at 60 Hz: fps, latency, still time, CPU, RSS")
    parser.add_argument("--clients", default="1,2,4,8", help="comma-separated client counts")
    parser.add_argument("--duration", type=float, default=8.0, help="orbit seconds per client count")
    parser.add_argument("--size", default="1280x720", help="viewport WxH in CSS pixels (devicePixelRatio 1)")
    parser.add_argument("--paint", default="silver-metallic")
    parser.add_argument("--mesh", default="car")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--server-arg", action="append", default=[], help="extra flag for 'serve' (repeatable)")
    parser.set_defaults(handler=run)


# --- the server process ----------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServerProcess:
    def __init__(self, extra_args: list[str]):
        self.port = _free_port()
        self.tmp = tempfile.TemporaryDirectory(prefix="clearcoat-bench-")
        cmd = [sys.executable, "-m", "server", "serve", "--port", str(self.port), "--log-level", "warning",
               "--database", str(Path(self.tmp.name) / "bench.db"), "--max-sessions", "64", *extra_args]  # fmt: skip
        self.proc = subprocess.Popen(cmd, cwd=REPO_ROOT)

    @property
    def http(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def wait_ready(self, timeout_s: float = 300.0) -> float:
        """Wait until ``/healthz`` says ready (the warm-up done); the seconds that took."""
        import httpx

        t0 = time.monotonic()
        deadline = t0 + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}")
            try:
                r = httpx.get(f"{self.http}/healthz", timeout=1.0)
                if r.status_code == 200 and r.json().get("ready", True):
                    return time.monotonic() - t0
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.2)
        raise RuntimeError("server was not ready (/healthz)")

    def wait_settled(self, timeout_s: float = 600.0) -> float:
        """Wait until the work after ``ready`` is done (the warm-up's remaining steps, the
        catalog's swatches and their bakes, ``/healthz``); the seconds that took. The memory
        figures after each N are then the steady state, not a swatch caught half rendered
        (measured once: render process 849 MiB PSS 2 s after the N = 8 orbit, 609 of it
        anonymous, while the swatches rendered)."""
        import httpx

        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            try:
                body = httpx.get(f"{self.http}/healthz", timeout=2.0).json()
                warm, catalog = body.get("warmup", {}), body.get("catalog", {})
                if (warm.get("done", 0) >= warm.get("total", 0) and catalog.get("total", 0) > 0
                        and catalog.get("done", 0) >= catalog["total"] and not body.get("baking")):
                    break
            except (httpx.HTTPError, ValueError):
                pass
            time.sleep(0.5)
        time.sleep(IDLE_SETTLE_S)  # the render process trims its heap after 1 s without a job
        return time.monotonic() - t0

    def pids(self) -> list[int]:
        """The server and its descendants (the render process)."""
        return descendants(self.proc.pid)

    def cpu_s(self) -> float:
        """User + system CPU seconds of the server and its render process (all threads)."""
        return sum(process_cpu_s(pid) for pid in self.pids())

    def pss_mb(self) -> float:
        """Proportional set size in MiB over the server and its render process: shared pages
        (numpy, Mesa) split between the processes instead of counted in each."""
        total = 0.0
        for pid in self.pids():
            try:
                for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                    if line.startswith("Pss:"):
                        total += int(line.split()[1]) / 1024.0
            except OSError:
                continue
        return total

    def _nice(self) -> int:
        try:
            return int(Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()[16])
        except OSError:
            return 0

    def processes(self) -> list[dict]:
        """Each process of the server: pid, kind ('server', 'render' (the interactive render
        process: EGL mapped), 'stills' (the stills lane's, at nice 10, alive while snapshots are
        rendered and released when idle), 'upload' (upload workers), 'other' (the resource
        tracker)), PSS and RSS high-water mark (MiB), and whether matplotlib is mapped (its
        compiled modules in /proc/PID/maps: imported)."""
        out = []
        for pid in self.pids():
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                pss = sum(int(line.split()[1]) for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()
                          if line.startswith("Pss:")) / 1024.0  # fmt: skip
                hwm = sum(int(line.split()[1]) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                          if line.startswith("VmHWM:")) / 1024.0  # fmt: skip
                maps = Path(f"/proc/{pid}/maps").read_text()
                nice = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[16])
            except OSError:
                continue
            # the stills lane (snapshots) is the render process nicer than the server (nice 10 more,
            # capped at 19)
            render = "stills" if nice > self._nice() else "render"
            kind = ("server" if pid == self.proc.pid else "other" if "resource_tracker" in cmd
                    else render if "libEGL" in maps else "upload")  # fmt: skip
            out.append({"pid": pid, "kind": kind, "pss_mb": pss, "rss_high_water_mb": hwm,
                        "matplotlib_mapped": "/matplotlib/" in maps, "scipy_mapped": "/scipy/" in maps,
                        "pss_by_mapping_mb": {k: round(v, 1) for k, v in pss_breakdown_mb(pid).items()}})  # fmt: skip
        return out

    def pss_by_process_mb(self) -> dict[str, float]:
        """PSS (MiB) by kind of process (:meth:`processes`)."""
        out: dict[str, float] = {}
        for p in self.processes():
            out[p["kind"]] = out.get(p["kind"], 0.0) + p["pss_mb"]
        return out

    def rss_mb(self) -> tuple[float, float]:
        """(current, peak) resident set size in MiB, summed over the server and its render process
        (shared pages are counted in each, so this is an upper bound)."""
        now = peak = 0.0
        for pid in self.pids():
            try:
                lines = Path(f"/proc/{pid}/status").read_text().splitlines()
            except OSError:
                continue
            for line in lines:
                key, _, rest = line.partition(":")
                if key == "VmRSS":
                    now += int(rest.split()[0]) / 1024.0
                elif key == "VmHWM":
                    peak += int(rest.split()[0]) / 1024.0
        return now, peak

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.tmp.cleanup()


# --- one client --------------------------------------------------------------------------------


class Client:
    def __init__(self, index: int, http: str, state: dict):
        self.index = index
        self.http = http
        self.state = state
        self.sent_at: dict[int, float] = {}
        self.latencies_ms: list[float] = []
        self.frame_bytes: list[int] = []
        self.frames = 0
        self.render_ms: list[float] = []
        self.still_ms: float | None = None

    async def run(self, duration_s: float, warm: asyncio.Event, start: asyncio.Future) -> None:
        import httpx
        import websockets

        from server.stream.frames import unpack_frame

        async with httpx.AsyncClient() as http:
            r = await http.post(f"{self.http}/api/sessions", json=self.state, timeout=30)
            r.raise_for_status()
            url = self.http.replace("http", "ws", 1) + r.json()["stream_url"]
            auth = {"X-Session-Token": r.json()["token"]}  # the session's own token (docs/security.md)
        async with websockets.connect(url, compression=None, max_size=None, additional_headers=auth) as ws:
            async def receive_until(predicate, timeout_s: float):
                deadline = time.perf_counter() + timeout_s
                while True:
                    message = await asyncio.wait_for(ws.recv(), max(0.001, deadline - time.perf_counter()))
                    if isinstance(message, bytes):
                        header, _ = unpack_frame(message)
                        await ws.send(json.dumps({"type": "ack", "frame_id": header.frame_id}))
                        if predicate(header, len(message)):
                            return header

            await receive_until(lambda h, n: h.quality == 1, 120.0)  # warm-up: the first still frame
            warm.set()
            start_at = await start  # every client is warm: orbit together
            await asyncio.sleep(max(0.0, start_at - time.perf_counter()))
            orbit = asyncio.create_task(self._orbit(ws, duration_s))
            state_box: dict[str, float] = {}

            def watch(header, size: int) -> bool:
                if not orbit.done():
                    if header.client_seq in self.sent_at:
                        self.frames += 1
                        self.frame_bytes.append(size)
                        self.latencies_ms.append((time.perf_counter() - self.sent_at[header.client_seq]) * 1e3)
                        self.render_ms.append(header.render_ms)
                    return False
                last_seq = orbit.result()
                if header.quality == 1 and header.client_seq == last_seq:
                    state_box["still_ms"] = (time.perf_counter() - self.sent_at[last_seq]) * 1e3
                    return True
                return False

            try:
                await receive_until(watch, duration_s + STILL_TIMEOUT_S)
                self.still_ms = state_box["still_ms"]
            except asyncio.TimeoutError:  # reported as a missing still frame, not a crash
                self.still_ms = None
        async with httpx.AsyncClient() as http:
            await http.delete(f"{self.http}/api/sessions/{r.json()['id']}", headers=auth)

    async def _orbit(self, ws, duration_s: float) -> int:
        start = time.perf_counter()
        seq = 0
        azimuth0 = 35.0 + 45.0 * self.index
        while True:
            seq += 1
            now = time.perf_counter()
            last = now - start >= duration_s
            state = {"camera": {"azimuth_deg": azimuth0 + ORBIT_DEG_PER_S * (now - start)}, "interacting": not last}
            self.sent_at[seq] = time.perf_counter()
            await ws.send(json.dumps({"type": "state", "state": state, "seq": seq}))
            if last:
                return seq
            await asyncio.sleep(max(0.0, start + seq / INPUT_HZ - time.perf_counter()))

    def summary(self, duration_s: float) -> dict:
        lat = np.asarray(self.latencies_ms) if self.latencies_ms else np.asarray([np.nan])
        return {
            "client": self.index,
            "fps": self.frames / duration_s,
            "latency_p50_ms": float(np.percentile(lat, 50)),
            "latency_p95_ms": float(np.percentile(lat, 95)),
            "bytes_per_frame": float(np.mean(self.frame_bytes)) if self.frame_bytes else None,
            "render_ms_p50": float(np.median(self.render_ms)) if self.render_ms else None,
            "still_after_last_input_ms": self.still_ms,
        }


async def _run_clients(server: ServerProcess, n: int, duration_s: float, state: dict) -> dict:
    clients = [Client(i, server.http, state) for i in range(n)]
    # every client warms up (session, first still frame), then all orbit together from one time
    warm = [asyncio.Event() for _ in clients]
    start: asyncio.Future = asyncio.get_running_loop().create_future()
    rss_peak = [0.0]
    pss_peak = [0.0]

    async def sample_rss() -> None:
        while True:
            rss_peak[0] = max(rss_peak[0], server.rss_mb()[0])
            pss_peak[0] = max(pss_peak[0], server.pss_mb())
            await asyncio.sleep(0.25)

    sampler = asyncio.create_task(sample_rss())
    tasks = [asyncio.create_task(c.run(duration_s, w, start)) for c, w in zip(clients, warm)]
    all_warm = asyncio.ensure_future(asyncio.gather(*(w.wait() for w in warm)))
    await asyncio.wait([all_warm, *tasks], return_when=asyncio.FIRST_COMPLETED)
    for task in tasks:
        if task.done() and task.exception() is not None:
            raise task.exception()  # a client failed before the orbit: no figures
    await all_warm
    await asyncio.sleep(1.0)  # let the last warm-up's still frames drain
    start_at = time.perf_counter() + 0.2
    start.set_result(start_at)
    await asyncio.sleep(max(0.0, start_at - time.perf_counter()))
    cpu0, t0 = server.cpu_s(), time.perf_counter()
    await asyncio.sleep(duration_s)
    cpu1, t1 = server.cpu_s(), time.perf_counter()
    await asyncio.gather(*tasks)
    sampler.cancel()
    # the last still frames drain; then the steady state, not a transient peak (the render process
    # frees its render targets and trims its heap after 1 s without a job: IDLE_TRIM_S)
    await asyncio.sleep(2.0)
    pss_end = server.pss_by_process_mb()
    by_mapping = {p["kind"]: p["pss_by_mapping_mb"] for p in server.processes() if p["kind"] in ("server", "render")}
    per_client = [c.summary(duration_s) for c in clients]
    fps = [c["fps"] for c in per_client]
    return {
        "clients": n,
        "per_client": per_client,
        "fps_min": min(fps),
        "fps_max": max(fps),
        "fps_total": sum(fps),
        "fairness_min_over_max": min(fps) / max(fps) if max(fps) > 0 else 0.0,
        "load_average_1min": os.getloadavg()[0],
        "server_cpu_cores": (cpu1 - cpu0) / (t1 - t0),
        "server_rss_peak_mb": rss_peak[0],
        "server_pss_peak_mb": pss_peak[0],
        "server_pss_end_mb": sum(pss_end.values()),
        # the issue's figure: the server and its render process (no upload worker runs until an upload)
        "server_plus_render_pss_end_mb": pss_end.get("server", 0.0) + pss_end.get("render", 0.0),
        "pss_end_by_process_mb": pss_end,
        # what holds it (server/bench/smaps.py): libraries, heap, anonymous memory, JIT code
        "pss_end_by_mapping_mb": by_mapping,
        # share of the time the render process was busy: frames/s in all x median render time
        "gl_busy_fraction": sum(fps) * float(np.median([m for c in clients for m in c.render_ms] or [0.0])) / 1e3,
    }


def machine() -> dict:
    """CPU, cores, Python, GL_RENDERER and the 1-minute load average now (at a bench's start:
    ``common.machine_state`` reads it)."""
    info = {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(), "python": platform.python_version(),
            "load_average_1min": round(os.getloadavg()[0], 2)}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        from server.render.context import create_context

        ctx = create_context()
        info["gl_renderer"] = ctx.info.get("GL_RENDERER")
        ctx.release()
    except Exception as exc:  # the bench still runs; the JSON says why the GL name is missing
        info["gl_renderer"] = f"unknown ({exc})"
    return info


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)


def run(args: argparse.Namespace) -> int:
    counts = [int(c) for c in args.clients.split(",") if c.strip()]
    width, height = (int(v) for v in args.size.lower().split("x"))
    state = {"paints": [args.paint], "mesh": args.mesh, "viewport": {"width_px": width, "height_px": height, "device_pixel_ratio": 1.0}}
    host = machine()
    host["load_average_1min_at_start"] = os.getloadavg()[0]
    print(f"machine: {host['cpu']}, {host['cores']} cores, GL: {host['gl_renderer']}")
    server = ServerProcess(args.server_arg)
    results = []
    startup: dict = {}
    try:
        startup["ready_s"] = server.wait_ready()
        # the start-up peak: the warm-up's compiles (llvmpipe) and mesh levels, before any session
        startup["processes"] = server.processes()
        startup["rss_high_water_mb"] = {p["kind"]: p["rss_high_water_mb"] for p in startup["processes"]}
        startup["pss_mb"] = {p["kind"]: p["pss_mb"] for p in startup["processes"]}
        print(f"ready in {startup['ready_s']:.1f} s; start-up RSS high-water mark "
              + ", ".join(f"{k} {v:.0f} MiB" for k, v in startup["rss_high_water_mb"].items())
              + "; PSS " + ", ".join(f"{k} {v:.0f}" for k, v in startup["pss_mb"].items())
              + "; matplotlib mapped in " + (", ".join(p["kind"] for p in startup["processes"] if p["matplotlib_mapped"]) or "none"))  # fmt: skip
        startup["settled_s"] = server.wait_settled()
        startup["settled_pss_mb"] = server.pss_by_process_mb()
        print(f"settled (the steps after ready, the catalog's swatches) {startup['settled_s']:.1f} s later; PSS "
              + ", ".join(f"{k} {v:.0f}" for k, v in startup["settled_pss_mb"].items()))
        for n in counts:
            result = asyncio.run(_run_clients(server, n, args.duration, state))
            results.append(result)
            print(f"\nN = {n}: server CPU {result['server_cpu_cores']:.2f} cores, RSS peak {result['server_rss_peak_mb']:.0f} MiB "
                  f"(PSS peak {result['server_pss_peak_mb']:.0f}, after {result['server_pss_end_mb']:.0f}: "
                  + ", ".join(f"{k} {v:.0f}" for k, v in result["pss_end_by_process_mb"].items()) + "), "
                  f"{result['fps_total']:.1f} frames/s in all, "
                  f"GL busy {result['gl_busy_fraction']:.0%}, slowest/fastest {result['fairness_min_over_max']:.2f}, "
                  f"load average {result['load_average_1min']:.1f}")  # fmt: skip
            print(f"{'client':>6} {'fps':>6} {'lat p50 ms':>10} {'lat p95 ms':>10} {'kB/frame':>9} {'render ms':>9} {'still ms':>9}")
            for c in result["per_client"]:
                kb = c["bytes_per_frame"] / 1024 if c["bytes_per_frame"] else None
                print(f"{c['client']:>6} {c['fps']:>6.1f} {_fmt(c['latency_p50_ms'], '10.1f')} {_fmt(c['latency_p95_ms'], '10.1f')} "
                      f"{_fmt(kb, '9.1f')} {_fmt(c['render_ms_p50'], '9.1f')} {_fmt(c['still_after_last_input_ms'], '9.0f')}")  # fmt: skip
    finally:
        _, hwm = server.rss_mb() if server.proc.poll() is None else (0.0, 0.0)
        final = server.processes() if server.proc.poll() is None else []
        server.stop()
    report = {
        "bench": "stream",
        "machine": host,
        "command": "python -m server bench stream " + " ".join(sys.argv[3:]),
        "size": [width, height],
        "paint": args.paint,
        "mesh": args.mesh,
        "input_hz": INPUT_HZ,
        "duration_s": args.duration,
        "server_rss_high_water_mb": hwm,
        "startup": startup,
        "rss_high_water_end_by_process_mb": {p["kind"]: p["rss_high_water_mb"] for p in final},
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(f"\nwrote {args.out}")
    return 0
