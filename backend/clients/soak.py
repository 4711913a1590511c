"""`synergyfit loadtest --soak N`: a server's memory over many sessions' lives.

Starts `synergyfit serve` (SQLite) and runs N connected sessions through their whole life,
`--concurrency` at a time: each is created, started and given a device token over the API,
played to its planned end by a reference device over the task WebSocket, and finished. Every
`--watch-every`-th session has a dashboard and a 3D viewer open while it runs, closed when it
ends, so watchers come and go as they do in a clinic. Every `SAMPLES`-th of the run, the
server's resident memory and open file descriptors are read from /proc and printed; at the
end, their growth over the second half (after the first half has warmed every cache and
pool): a server that keeps something per session grows with the sessions it has seen.
"""

import argparse
import asyncio
import contextlib
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx

from backend.clients.device import ReferenceDevice, task_url
from backend.clients.proc import open_descriptors, resident_mb
from backend.clients.watchers import Dashboard, Viewer, view_address
from backend.local.localserver import LocalServer
from personalizer import SUBJECTS, GreyBoxPatient

SAMPLES = 10
"""Memory and descriptors are read this many times over the run (and once before it)."""


@dataclass(frozen=True)
class Sample:
    sessions: int
    """Sessions finished when it was taken."""
    resident_mb: float
    open_fds: int


def sample(pid: int, sessions: int) -> Sample:
    return Sample(sessions, resident_mb(pid), open_descriptors(pid))


async def one_life(http: httpx.AsyncClient, url: str, k: int, reaches: int, watch: bool) -> str:
    """Session `k`: created, started, played to its end (watched, if `watch`); its end state."""
    patient = (await http.post("/api/patients", json={"code": f"SOAK-{k:05d}"})).json()
    body = {"task": "connected", "iterations": reaches, "stop_when_confident": False}
    session = (await http.post(f"/api/patients/{patient['id']}/sessions", json=body)).json()
    session_id = session["id"]
    (await http.post(f"/api/sessions/{session_id}/start")).raise_for_status()
    token = (await http.post(f"/api/sessions/{session_id}/device-token")).json()["token"]
    watchers = []
    if watch:
        bearer = http.headers["Authorization"].split()[1]
        viewer = Viewer(view_address((await http.get(f"/api/sessions/{session_id}/view")).json()))
        dashboard = Dashboard(url, session_id, bearer)
        watchers = [asyncio.create_task(dashboard.watch()), asyncio.create_task(viewer.watch())]
    device = ReferenceDevice(GreyBoxPatient(SUBJECTS["AB"[k % 2]], seed=k))
    state = await device.play(task_url(url, session_id), token, max_wait_s=30)
    for watcher in watchers:
        watcher.cancel()
    await asyncio.gather(*watchers, return_exceptions=True)
    return state


async def soak(
    url: str, token: str, pid: int, args: argparse.Namespace
) -> tuple[list[Sample], dict[str, int]]:
    samples = [sample(pid, 0)]
    every = max(1, args.soak // SAMPLES)
    ends: dict[str, int] = {}
    next_k = 0
    headers = {"Authorization": f"Bearer {token}"}
    # connections idle for less than the server's keep-alive (uvicorn: 5 s), so none is
    # reused just as the server closes it
    limits = httpx.Limits(keepalive_expiry=2.0)
    async with httpx.AsyncClient(base_url=url, headers=headers, timeout=60, limits=limits) as http:

        async def worker() -> None:
            nonlocal next_k
            while next_k < args.soak:
                k, next_k = next_k, next_k + 1
                state = await one_life(http, url, k, args.reaches, k % args.watch_every == 0)
                ends[state] = ends.get(state, 0) + 1
                done = sum(ends.values())
                if done % every == 0:
                    samples.append(sample(pid, done))
                    s = samples[-1]
                    print(
                        f"{done:6d} sessions: resident {s.resident_mb:7.1f} MB,"
                        f" {s.open_fds:4d} open descriptors",
                        flush=True,
                    )

        async with asyncio.timeout(args.timeout):
            await asyncio.gather(*(worker() for _ in range(args.concurrency)))
    return samples, ends


def run(args: argparse.Namespace) -> int:
    """The soak: prints its samples and the growth over its second half; 0 if every session
    finished."""
    with tempfile.TemporaryDirectory(prefix="synergyfit-soak-") as folder:
        server = LocalServer(Path(folder))
        try:
            server.start()
            clinic = server.clinic()
            token = clinic.http.headers["Authorization"].split()[1]
            clinic.close()
            print(
                f"soak: {args.soak} connected sessions × {args.reaches} reaches,"
                f" {args.concurrency} at a time, every {args.watch_every}th watched"
                f" by a dashboard and a 3D viewer while it runs",
                flush=True,
            )
            started = time.perf_counter()
            samples, ends = asyncio.run(soak(server.url, token, server.process.pid, args))
            wall_s = time.perf_counter() - started
        except TimeoutError:
            print(f"soak: not done after {args.timeout:.0f} s")
            return 1
        finally:
            with contextlib.suppress(Exception):
                server.stop()
    half = samples[len(samples) // 2]
    last = samples[-1]
    counted = ", ".join(f"{n} {state}" for state, n in ends.items())
    print(
        f"{sum(ends.values())} sessions in {wall_s:.0f} s ({counted});"
        f" from {half.sessions} to {last.sessions} sessions: resident memory"
        f" {half.resident_mb:.1f} → {last.resident_mb:.1f} MB"
        f" ({last.resident_mb - half.resident_mb:+.1f} MB), open descriptors"
        f" {half.open_fds} → {last.open_fds}"
    )
    return 0 if ends.get("finished", 0) == args.soak else 1
