"""`synergyfit loadtest --floor`: what a reach cannot cost less than on this machine.

Two floors, each measured as the live path's own work is:
- a bare durable SQLite commit of what a reach writes (one UPDATE of a session row and one
  INSERT of an iteration row, WAL with ``synchronous=FULL``, as `storage.db` sets it), one
  after the other: CPU and wall time per commit, and each commit's latency (p50, p99, max);
  then the same commits paced at the paced goal's rate (100 devices × 1 reach a second, where
  each reach commits alone), whose latency tail is the disk's fsync tail that the paced goal's
  p99 cannot go under;
- a bare FastAPI WebSocket echo under uvicorn with the server's own settings (its own
  process), 10 clients sending back to back as the load test's devices do: the server's CPU
  per message and the round trip's p50 and p99.
The load test's figures (`synergyfit loadtest`) stand beside these.
"""

import asyncio
import multiprocessing
import sqlite3
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import uvicorn
from fastapi import FastAPI, WebSocket, WebSocketDisconnect
from websockets.asyncio.client import connect

from backend.clients.proc import cpu_seconds
from backend.local.localserver import free_port

COMMITS = 2000
PACED_PER_S = 100
"""The paced goal's rate (`goals.TAIL_LOAD`): 100 devices × 1 reach a second."""
CLIENTS, MESSAGES = 10, 500
REACH = '{"iteration": 7, "end_error_cm": 1.25, "reach_time_s": 1.1}'


@dataclass(frozen=True)
class Latency:
    """The p50, p99 and max of a sample, in ms."""

    p50_ms: float
    p99_ms: float
    max_ms: float

    @classmethod
    def of(cls, ms: list[float]) -> "Latency":
        p50, p99 = np.percentile(ms, [50, 99])
        return cls(float(p50), float(p99), max(ms))

    def __str__(self) -> str:
        return f"p50 {self.p50_ms:.2f} ms, p99 {self.p99_ms:.2f} ms, max {self.max_ms:.2f} ms"


def sqlite_commits(folder: Path, commits: int, per_s: float = 0.0) -> tuple[float, list[float]]:
    """CPU ms per commit, and each commit's wall ms, of `commits` durable commits of a reach's
    two rows one at a time: back to back, or at `per_s` a second when given."""
    db = sqlite3.connect(folder / "floor.db")
    for pragma in ("journal_mode=WAL", "synchronous=FULL", "fullfsync=ON"):
        db.execute(f"PRAGMA {pragma}")
    db.execute("CREATE TABLE s (id INTEGER PRIMARY KEY, n INTEGER, theta REAL, state TEXT)")
    db.execute(
        "CREATE TABLE i (id INTEGER PRIMARY KEY, s INTEGER, n INTEGER, theta REAL, score REAL,"
        " trajectory TEXT, UNIQUE (s, n))"
    )
    db.execute("INSERT INTO s VALUES (1, 1, 1.0, ?)", ("x" * 3000,))
    db.commit()
    walls, cpu, start = [], time.process_time(), time.perf_counter()
    for n in range(1, commits + 1):
        if per_s and (wait := start + (n - 1) / per_s - time.perf_counter()) > 0:
            time.sleep(wait)
        begun = time.perf_counter()
        db.execute(
            "UPDATE s SET n = ?, theta = ?, state = ? WHERE id = 1 AND n = ?",
            (n + 1, 1.1, "y" * 3000, n),
        )
        db.execute("INSERT INTO i (s, n, theta, score) VALUES (1, ?, 1.1, 120.5)", (n,))
        db.commit()
        walls.append(1000 * (time.perf_counter() - begun))
    cpu = time.process_time() - cpu
    db.close()
    return 1000 * cpu / commits, walls


echo = FastAPI()


@echo.websocket("/echo")
async def echo_socket(websocket: WebSocket) -> None:
    await websocket.accept()
    try:
        while True:
            await websocket.send_text(await websocket.receive_text())
    except WebSocketDisconnect:
        pass


def _serve(port: int) -> None:
    uvicorn.run(echo, host="127.0.0.1", port=port, ws_ping_interval=10, log_level="warning")


async def _clients(port: int, messages: int) -> list[float]:
    async def client() -> list[float]:
        times = []
        async with connect(f"ws://127.0.0.1:{port}/echo", compression=None) as ws:
            for _ in range(messages):
                sent = time.perf_counter()
                await ws.send(REACH)
                await ws.recv()
                times.append(time.perf_counter() - sent)
        return times

    return [t for times in await asyncio.gather(*(client() for _ in range(CLIENTS))) for t in times]


def websocket_echo(messages: int = MESSAGES) -> tuple[float, float, float]:
    """(server CPU ms per message, round trip p50 ms, p99 ms) of the bare echo."""
    port = free_port()
    server = multiprocessing.get_context("spawn").Process(target=_serve, args=(port,), daemon=True)
    server.start()
    try:
        for _ in range(200):
            try:
                asyncio.run(_warm(port))
                break
            except OSError:
                time.sleep(0.05)
        before = cpu_seconds(server.pid)
        round_trips = asyncio.run(_clients(port, messages))
        cpu_ms = 1000 * (cpu_seconds(server.pid) - before) / len(round_trips)
    finally:
        server.terminate()
        server.join(10)
    p50, p99 = np.percentile(1000 * np.array(round_trips), [50, 99])
    return cpu_ms, float(p50), float(p99)


async def _warm(port: int) -> None:
    async with connect(f"ws://127.0.0.1:{port}/echo") as ws:
        await ws.send(REACH)
        await ws.recv()


@dataclass(frozen=True)
class Floor:
    commit_cpu_ms: float
    commit_wall_ms: float
    commit: Latency
    """A durable commit's latency, back to back."""
    paced_commit: Latency
    """A durable commit's latency at `PACED_PER_S` a second: each alone, as in the paced goal."""
    echo_cpu_ms: float
    echo_p50_ms: float
    echo_p99_ms: float


def run(commits: int = COMMITS, messages: int = MESSAGES) -> Floor:
    """Both floors, measured and printed."""
    with tempfile.TemporaryDirectory(prefix="synergyfit-floor-") as folder:
        cpu_ms, walls = sqlite_commits(Path(folder), commits)
    with tempfile.TemporaryDirectory(prefix="synergyfit-floor-") as folder:
        paced = Latency.of(sqlite_commits(Path(folder), commits, PACED_PER_S)[1])
    wall_ms, commit = sum(walls) / len(walls), Latency.of(walls)
    print(
        f"floor: a durable SQLite commit of a reach's two rows: {cpu_ms:.3f} ms CPU,"
        f" {wall_ms:.2f} ms wall ({1000 / wall_ms:.0f} commits/s one after the other)"
    )
    print(f"floor: a durable commit's latency, {commits} back to back: {commit}")
    print(f"floor: a durable commit's latency, {commits} at {PACED_PER_S} a second: {paced}")
    echo_cpu_ms, p50, p99 = websocket_echo(messages)
    print(
        f"floor: a bare FastAPI WebSocket echo, {CLIENTS} clients back to back:"
        f" {echo_cpu_ms:.3f} ms server CPU per message, round trip p50 {p50:.2f} ms,"
        f" p99 {p99:.2f} ms"
    )
    return Floor(cpu_ms, wall_ms, commit, paced, echo_cpu_ms, p50, p99)
