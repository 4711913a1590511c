"""`synergyfit loadtest`: many reference devices against a real server, then every row checked.

Starts `synergyfit serve` on a free loopback port with a fresh SQLite file in a temporary
folder, gives each device a patient and a started connected session, and runs the devices
concurrently in this process (asyncio; `backend.device.ReferenceDevice`, the reference device
itself). Each sends its next reach as soon as it has θ, or after `--pace` seconds as a patient
would (then the devices start at random offsets within one pace: patients are not in step).

Prints reaches per second, the round trip (reach sent → next θ received) at p50 and p99, and
the server's CPU time per reach; then reads the database file directly: every session must
hold iterations 1..R exactly once, every acknowledged one among them, and be finished.
Loopback only, bounded by `--timeout`; the server is stopped at the end whatever happens.
"""

import argparse
import asyncio
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sqlalchemy import bindparam, text

import storage
from backend.device import ReferenceDevice, task_url
from backend.localserver import LocalServer
from personalizer import SUBJECTS, GreyBoxPatient


@dataclass
class Check:
    """What the database holds after the run."""

    rows: int
    lost: int
    """Iterations a device had acknowledged that are not stored."""
    duplicated: int
    """Iterations stored more than once (the unique constraint should make this impossible)."""
    gaps: int
    """Sessions whose stored indices are not exactly 1..R."""
    unfinished: int


def check_database(url: str, acknowledged: dict[int, list[int]], reaches: int) -> Check:
    """Compare the iterations each device saw acknowledged with the stored rows."""
    engine = storage.make_engine(url)
    query = text('SELECT session_id, "index" FROM iterations WHERE session_id IN :ids').bindparams(
        bindparam("ids", expanding=True)
    )
    states = text("SELECT id, state FROM fitting_sessions WHERE id IN :ids").bindparams(
        bindparam("ids", expanding=True)
    )
    stored: dict[int, list[int]] = {sid: [] for sid in acknowledged}
    with engine.connect() as connection:
        for session_id, index in connection.execute(query, {"ids": list(acknowledged)}):
            stored[session_id].append(index)
        finished = {
            sid
            for sid, state in connection.execute(states, {"ids": list(acknowledged)})
            if state == "finished"
        }
    engine.dispose()
    expected = list(range(1, reaches + 1))
    return Check(
        rows=sum(map(len, stored.values())),
        lost=sum(len(set(acked) - set(stored[sid])) for sid, acked in acknowledged.items()),
        duplicated=sum(len(indices) - len(set(indices)) for indices in stored.values()),
        gaps=sum(sorted(indices) != expected for indices in stored.values()),
        unfinished=len(set(acknowledged) - finished),
    )


async def run_devices(
    url: str, sessions: list[tuple[int, str]], pace_s: float, timeout_s: float
) -> tuple[list[ReferenceDevice], float]:
    devices = [
        ReferenceDevice(GreyBoxPatient(SUBJECTS["AB"[i % 2]], seed=i), pace_s=pace_s)
        for i in range(len(sessions))
    ]
    starts = np.random.default_rng(0).uniform(0, pace_s, len(sessions))

    async def play(device: ReferenceDevice, session_id: int, token: str, start_s: float) -> None:
        await asyncio.sleep(start_s)  # patients do not all reach in step
        await device.play(task_url(url, session_id, token), max_wait_s=10)

    started = time.perf_counter()
    async with asyncio.timeout(timeout_s):
        await asyncio.gather(
            *(
                play(d, session_id, token, start_s)
                for d, (session_id, token), start_s in zip(devices, sessions, starts, strict=True)
            )
        )
    return devices, time.perf_counter() - started


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux's /proc; NaN elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def print_figures(devices: list[ReferenceDevice], wall_s: float, server_cpu_s: float) -> None:
    round_trips_ms = 1000 * np.array([r.round_trip_s for d in devices for r in d.acknowledged])
    reaches = len(round_trips_ms)
    p50, p99 = np.percentile(round_trips_ms, [50, 99])
    print(
        f"{reaches} reaches in {wall_s:.1f} s: {reaches / wall_s:.0f} reaches/s;"
        f" round trip p50 {p50:.1f} ms, p99 {p99:.1f} ms, max {round_trips_ms.max():.0f} ms"
    )
    cpu_ms = 1000 * server_cpu_s / reaches
    print(f"server CPU {cpu_ms:.1f} ms per reach: at most {1000 / cpu_ms:.0f} reaches/s per core")


def loadtest(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="synergyfit-loadtest-") as root:
        server = LocalServer(Path(root)).start()
        try:
            clinic = server.clinic()
            sessions = [
                clinic.connected_session(
                    f"LOAD-{i:04d}",
                    args.reaches,
                    personalizer=args.personalizer,
                    stop_when_confident=False,
                )
                for i in range(args.sessions)
            ]
            clinic.close()
            print(
                f"{args.sessions} connected sessions × {args.reaches} reaches on {server.url}"
                f" (SQLite; pace {args.pace} s; personalizer {args.personalizer or 'default'})",
                flush=True,
            )
            cpu_before = cpu_seconds(server.process.pid)
            devices, wall_s = asyncio.run(
                run_devices(server.url, sessions, args.pace, args.timeout)
            )
            server_cpu_s = cpu_seconds(server.process.pid) - cpu_before
        except TimeoutError:
            print(f"loadtest: not done after {args.timeout:.0f} s", file=sys.stderr)
            return 1
        finally:
            server.stop()
        print_figures(devices, wall_s, server_cpu_s)
        acknowledged = {
            session_id: [r.iteration for r in d.acknowledged]
            for d, (session_id, _) in zip(devices, sessions, strict=True)
        }
        check = check_database(server.database_url, acknowledged, args.reaches)
    print(
        f"database: {check.rows} rows, {check.lost} lost, {check.duplicated} duplicated,"
        f" {check.gaps} sessions with gaps, {check.unfinished} unfinished"
    )
    return 0 if check.lost == check.duplicated == check.gaps == check.unfinished == 0 else 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sessions", type=int, default=100, choices=range(1, 1001), metavar="N")
    parser.add_argument("--reaches", type=int, default=50, choices=range(1, 1001), metavar="R")
    parser.add_argument(
        "--pace", type=float, default=0.0, help="seconds each device waits before a reach"
    )
    parser.add_argument("--personalizer", help="default: the product's default")
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="give up after this many seconds"
    )
    parser.set_defaults(handler=loadtest)
