"""The page bench's CPU accounting (server/bench/cpu.py): each process's CPU lands in its group,
and the ceiling is the cores over the product's CPU per frame."""

import subprocess
import sys
import time

import pytest

from server.bench.cpu import GROUPS, CpuAccount, Snapshot

BURN_S = 0.3
#: burns BURN_S of its own CPU (not wall time: the machine may be loaded), says so, then idles
BURN = f"import time\nwhile time.process_time() < {BURN_S}: pass\nprint('done', flush=True)\ntime.sleep(60)"


def _burner(argv0: str) -> subprocess.Popen:
    return subprocess.Popen([argv0, "-c", BURN], stdout=subprocess.PIPE, text=True)


@pytest.fixture
def processes():
    started: list[subprocess.Popen] = []
    yield started
    for p in started:
        p.kill()
        p.wait()


def test_a_server_child_and_a_browser_are_counted_in_their_groups(tmp_path, processes):
    chromium = tmp_path / "chromium-standin"  # the browser is told by its executable's name
    chromium.symlink_to(sys.executable)
    # a "server" whose child burns (the render process's place), and a "browser" beside them
    server = subprocess.Popen([sys.executable, "-c", "import subprocess, sys\n"
                               f"subprocess.run([sys.executable, '-c', {BURN!r}])"],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    processes.append(server)
    account = CpuAccount(server.pid)
    before = account.snapshot()
    browser = _burner(str(chromium))
    processes.append(browser)
    assert server.stdout.readline().strip() == "done"
    assert browser.stdout.readline().strip() == "done"
    after = account.snapshot()
    result = CpuAccount.between(before, after, frames=10)
    ms = result["cpu_ms_per_frame"]
    # each burned BURN_S = 300 ms of CPU: 30 ms a frame over 10 frames (clock ticks of 10 ms)
    assert ms["server children"] == pytest.approx(1000 * BURN_S / 10, abs=5.0)
    assert ms["browser"] == pytest.approx(1000 * BURN_S / 10, abs=5.0)
    assert ms["server"] < 10.0  # the parent only waited (its interpreter's start-up at most)
    assert ms["other"] >= 0.0 and result["cores_busy"]["other"] >= 0.0


def test_the_ceiling_is_the_cores_over_the_products_cpu_per_frame():
    zero = dict.fromkeys(GROUPS, 0.0)
    a = Snapshot(0.0, {**zero, "other": 100.0})
    # 2 s, 40 frames: server 0.2 s, its children 1.0, browser 0.8, driver 0.4; the machine 3.0 busy in all
    b = Snapshot(2.0, {"server": 0.2, "server children": 1.0, "browser": 0.8, "driver": 0.4, "other": 103.0})
    r = CpuAccount.between(a, b, frames=40, cores=2)
    assert r["product_cpu_ms_per_frame"] == pytest.approx(50.0)  # (0.2 + 1.0 + 0.8) s / 40
    assert r["ceiling_fps"] == pytest.approx(40.0)  # 2 cores x 1000 / 50 ms
    assert r["server_ceiling_fps"] == pytest.approx(2000.0 / 30.0)  # the browser elsewhere: (0.2 + 1.0) s / 40
    assert r["cpu_ms_per_frame"]["driver"] == pytest.approx(10.0)  # counted, left out of the ceiling
    assert r["cores_busy"]["other"] == pytest.approx((3.0 - 2.4) / 2.0)  # the machine's busy less the bench's


def test_the_bench_process_itself_is_the_driver(processes):
    idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])  # a server that does nothing
    processes.append(idle)
    account = CpuAccount(idle.pid)
    a = account.snapshot()
    t0 = time.process_time()
    while time.process_time() - t0 < BURN_S:  # this process burns
        pass
    ms = CpuAccount.between(a, account.snapshot(), frames=1)["cpu_ms_per_frame"]
    assert ms["driver"] >= 1000 * BURN_S - 20.0
    assert ms["browser"] == 0.0
