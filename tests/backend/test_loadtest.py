"""`synergyfit loadtest` end to end, small: devices, dashboards and 3D viewers on a
real server, every row checked; its exit status says whether everything was clean. And the
CPU it counts: a server's with its children's, and the bound that puts on more processes. And
the floor: a durable commit's latency tail printed beside the paced goal."""

import os
import re
import subprocess
import sys
import time

import pytest

from backend.clients import floor
from backend.clients.goals import processes_bound, tail_floor
from backend.clients.loadtest import Figures
from backend.clients.proc import cpu_seconds, tree_cpu_seconds
from backend.local.localserver import synergyfit_command


def test_a_small_loadtest_with_dashboards_and_3d_viewers_is_clean():
    command = [*synergyfit_command(), "loadtest", "--sessions", "3", "--reaches", "8"]
    done = subprocess.run(
        [*command, "--pace", "0.2", "--watch", "2", "--timeout", "120"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "database: 24 rows, 0 lost, 0 duplicated, 0 sessions with gaps" in done.stdout
    assert "dashboards: 2 of 2 saw every iteration once, in order" in done.stdout
    viewers = re.search(r"3D viewers: (\d) of 2 were sent their scene: (\d+) messages", done.stdout)
    assert viewers and viewers[1] == "2" and int(viewers[2]) >= 2 * 8, done.stdout


def test_a_servers_cpu_counts_its_children_those_ended_included():
    burn = "import time\nend = time.process_time() + 0.3\nwhile time.process_time() < end: pass"
    before = tree_cpu_seconds(os.getpid())
    subprocess.run([sys.executable, "-c", burn], check=True, timeout=60)  # ended, and reaped
    ended = tree_cpu_seconds(os.getpid()) - before
    child = subprocess.Popen([sys.executable, "-c", f"{burn}\ntime.sleep(60)"])
    try:
        while cpu_seconds(child.pid) < 0.3:
            time.sleep(0.05)
        running = tree_cpu_seconds(os.getpid()) - before - ended
    finally:
        child.kill()
        child.wait()
    assert ended >= 0.25 and running >= 0.25


def test_more_processes_are_bounded_by_the_cpu_of_everything_a_reach_costs():
    one = Figures(1000, 250.0, 20.0, 50.0, 3.0, 6.0, cores_busy=1.5, cores_idle=0.5, clean=True)
    assert processes_bound(one, 2, cores=2) == pytest.approx(2 / 1.5)
    assert processes_bound(one, 2, cores=16) == 2.0  # then each process is the bound


def test_the_floor_prints_a_durable_commits_latency_tail_beside_the_paced_goal(capsys):
    base = floor.run(commits=50, messages=5)
    out = capsys.readouterr().out
    assert "floor: a durable SQLite commit of a reach's two rows: " in out
    assert "floor: a bare FastAPI WebSocket echo, 10 clients back to back: " in out
    for how in ("50 back to back", f"50 at {floor.PACED_PER_S} a second"):
        figures = r"p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms"
        line = re.search(rf"floor: a durable commit's latency, {how}: {figures}", out)
        assert line and 0 < float(line[1]) <= float(line[2]) <= float(line[3]), out
    paced = base.paced_commit
    assert 0 < paced.p50_ms <= paced.p99_ms <= paced.max_ms
    goal = tail_floor(base)
    assert f"the echo's p99 {base.echo_p99_ms:.1f} ms" in goal
    assert f"a durable commit alone p99 {paced.p99_ms:.1f} ms, max {paced.max_ms:.1f} ms" in goal
