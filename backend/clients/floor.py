"""`synergyfit loadtest --floor`: what a reach cannot cost less than on this machine.

Two floors, each measured as the live path's own work is:
- a bare durable SQLite commit of what a reach writes (one UPDATE of a session row and one
  INSERT of an iteration row, WAL with ``synchronous=FULL``, as `storage.db` sets it), one
  after the other: CPU and wall time per commit;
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

COMMITS = 1000
CLIENTS, MESSAGES = 10, 500
REACH = '{"iteration": 7, "end_error_cm": 1.25, "reach_time_s": 1.1}'


def sqlite_commit(folder: Path) -> tuple[float, float]:
    """(CPU ms, wall ms) of one durable commit of a reach's two rows."""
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
    cpu, wall = time.process_time(), time.perf_counter()
    for n in range(1, COMMITS + 1):
        db.execute(
            "UPDATE s SET n = ?, theta = ?, state = ? WHERE id = 1 AND n = ?",
            (n + 1, 1.1, "y" * 3000, n),
        )
        db.execute("INSERT INTO i (s, n, theta, score) VALUES (1, ?, 1.1, 120.5)", (n,))
        db.commit()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    db.close()
    return 1000 * cpu / COMMITS, 1000 * wall / COMMITS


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


async def _clients(port: int) -> list[float]:
    async def client() -> list[float]:
        times = []
        async with connect(f"ws://127.0.0.1:{port}/echo", compression=None) as ws:
            for _ in range(MESSAGES):
                sent = time.perf_counter()
                await ws.send(REACH)
                await ws.recv()
                times.append(time.perf_counter() - sent)
        return times

    return [t for times in await asyncio.gather(*(client() for _ in range(CLIENTS))) for t in times]


def websocket_echo() -> tuple[float, float, float]:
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
        round_trips = asyncio.run(_clients(port))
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
    echo_cpu_ms: float
    echo_p50_ms: float
    echo_p99_ms: float


def run() -> Floor:
    """Both floors, measured and printed."""
    with tempfile.TemporaryDirectory(prefix="synergyfit-floor-") as folder:
        cpu_ms, wall_ms = sqlite_commit(Path(folder))
    print(
        f"floor: a durable SQLite commit of a reach's two rows: {cpu_ms:.3f} ms CPU,"
        f" {wall_ms:.2f} ms wall ({1000 / wall_ms:.0f} commits/s one after the other)"
    )
    echo_cpu_ms, p50, p99 = websocket_echo()
    print(
        f"floor: a bare FastAPI WebSocket echo, {CLIENTS} clients back to back:"
        f" {echo_cpu_ms:.3f} ms server CPU per message, round trip p50 {p50:.2f} ms,"
        f" p99 {p99:.2f} ms"
    )
    return Floor(cpu_ms, wall_ms, echo_cpu_ms, p50, p99)
