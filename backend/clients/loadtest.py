"""`synergyfit loadtest`: many reference devices against real servers, then every row checked.

Starts `synergyfit serve` on a free loopback port with a fresh SQLite file in a temporary
folder, or, with ``--processes N`` (or ``--database postgresql``), N server processes over
one throw-away PostgreSQL database (`backend.local.localpostgres`). Gives each device a patient
and a started connected session, and runs the devices concurrently in this process
(asyncio; `backend.clients.device.ReferenceDevice`, the reference device itself), device i on
process i mod N. Each sends its next reach as soon as it has θ, or after `--pace` seconds as
a patient would (then the devices start at random offsets within one pace: patients are not
in step). ``--watch K`` puts a dashboard on the first K sessions, each on the process after
its device's (so with N > 1 every event it gets crossed processes), and checks that each saw
every iteration once, in order; and a 3D viewer on each of them (a viser client on the
session's scene, as the dashboard embeds it), checked to be sent its scene.

Prints reaches per second, the round trip (reach sent → next θ received) at p50 and p99, the
servers' CPU time per reach (all server processes together, the database not included), and
the CPU time per reach of everything the run kept busy: the servers, PostgreSQL's server and
backends, and this load client; what the machine's cores allow at that cost bounds what more
server processes can do (`goals`). With ``--sign-in-flood N``, all this while N anonymous
clients keep signing in with wrong passwords, each for an email of its own so the limiter
lets every one reach the password hash, the worst case for the live path. Then it reads the
database directly: every session must hold iterations 1..R exactly once, every acknowledged
one among them, and be finished. Loopback only, bounded by `--timeout`; the servers are
stopped at the end whatever happens.
"""

import argparse
import asyncio
import contextlib
import dataclasses
import multiprocessing
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.queues import Queue
from multiprocessing.synchronize import Event
from pathlib import Path

import httpx
import numpy as np
from sqlalchemy import bindparam, text

import storage
from backend.clients import floor, goals, soak
from backend.clients.device import ReferenceDevice, task_url
from backend.clients.proc import cpu_seconds, idle_cpu_seconds, tree_cpu_seconds
from backend.clients.watchers import Dashboard, Viewer, view_address
from backend.local.localserver import Clinic, LocalServer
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
    urls: list[str],
    sessions: list[tuple[int, str]],
    pace_s: float,
    timeout_s: float,
    dashboards: list[Dashboard],
    viewers: list[Viewer],
) -> tuple[list[ReferenceDevice], float]:
    devices = [
        ReferenceDevice(GreyBoxPatient(SUBJECTS["AB"[i % 2]], seed=i), pace_s=pace_s)
        for i in range(len(sessions))
    ]
    starts = np.random.default_rng(0).uniform(0, pace_s, len(sessions))

    async def play(device: ReferenceDevice, url: str, session: tuple[int, str], start_s: float):
        await asyncio.sleep(start_s)  # patients do not all reach in step
        session_id, token = session
        await device.play(task_url(url, session_id), token, max_wait_s=10)

    started = time.perf_counter()
    async with asyncio.timeout(timeout_s):
        watching = [asyncio.create_task(d.watch()) for d in dashboards]
        viewing = [asyncio.create_task(v.watch()) for v in viewers]
        await asyncio.sleep(0.2 if dashboards else 0)  # the dashboards are open before
        await asyncio.gather(
            *(
                play(device, urls[i % len(urls)], session, start_s)
                for i, (device, session, start_s) in enumerate(
                    zip(devices, sessions, starts, strict=True)
                )
            )
        )
        wall_s = time.perf_counter() - started
        await asyncio.gather(*watching)
    for view in viewing:
        view.cancel()
    await asyncio.gather(*viewing, return_exceptions=True)
    return devices, wall_s


async def sign_in_flood(url: str, clients: int, stop: Event) -> dict[str, int]:
    """`clients` concurrent wrong sign-ins, each attempt for a new email, until `stop`; how
    many answers of each status (or transport error)."""
    answers: dict[str, int] = {}

    async def client(c: int) -> None:
        async with httpx.AsyncClient(base_url=url, timeout=60) as http:
            k = 0
            while not stop.is_set():
                k += 1
                form = {"username": f"flood-{c}-{k}@clinic.example", "password": "guess"}
                try:
                    status = str((await http.post("/api/auth/token", data=form)).status_code)
                except httpx.TransportError as error:
                    status = type(error).__name__
                answers[status] = answers.get(status, 0) + 1

    await asyncio.gather(*(client(c) for c in range(clients)))
    return answers


def _flood_process(url: str, clients: int, stop: Event, results: Queue) -> None:
    results.put(asyncio.run(sign_in_flood(url, clients, stop)))


async def run_flooded(
    urls: list[str],
    sessions: list[tuple[int, str]],
    args: argparse.Namespace,
    dashboards: list[Dashboard],
    viewers: list[Viewer],
) -> tuple[list[ReferenceDevice], float]:
    """The devices' run, with `args.sign_in_flood` clients signing in to the first server
    meanwhile from a process of their own (in this one they would slow the devices' event
    loop, not the server)."""
    if not args.sign_in_flood:
        return await run_devices(urls, sessions, args.pace, args.timeout, dashboards, viewers)
    context = multiprocessing.get_context("spawn")
    stop, results = context.Event(), context.Queue()
    flood = context.Process(
        target=_flood_process, args=(urls[0], args.sign_in_flood, stop, results), daemon=True
    )
    flood.start()
    try:
        return await run_devices(urls, sessions, args.pace, args.timeout, dashboards, viewers)
    finally:
        stop.set()
        answers = await asyncio.to_thread(results.get, timeout=120)
        flood.join()
        counted = ", ".join(f"{n}× {status}" for status, n in sorted(answers.items()))
        print(f"sign-in flood ({args.sign_in_flood} clients, own process): {counted}")


def view_socket(clinic: Clinic, session_id: int) -> str:
    """The viser address the dashboard's 3D view of the session connects to."""
    return view_address(clinic.call("GET", f"/api/sessions/{session_id}/view"))


@dataclass(frozen=True)
class Spent:
    """CPU seconds a run cost, by whom."""

    servers: float
    database: float
    """PostgreSQL's server and backends (0 on SQLite: inside the servers)."""
    client: float
    """This process: the devices, the dashboards and viewers."""
    idle: float
    """The machine's cores idle meanwhile (all together): what more processes could have had."""


class CPU:
    """Counts the CPU time spent from now on by the servers, PostgreSQL and this process."""

    def __init__(self, servers: list[int], postgres: int | None) -> None:
        self._servers, self._postgres = servers, postgres
        self._before = self._now()

    def _now(self) -> Spent:
        database = 0.0 if self._postgres is None else tree_cpu_seconds(self._postgres)
        servers = sum(map(cpu_seconds, self._servers))
        return Spent(servers, database, time.process_time(), idle_cpu_seconds())

    def spent(self) -> Spent:
        now, before = self._now(), self._before
        differences = zip(dataclasses.astuple(now), dataclasses.astuple(before), strict=True)
        return Spent(*(a - b for a, b in differences))


@dataclass(frozen=True)
class Figures:
    """One run's figures, as printed."""

    reaches: int
    reaches_per_s: float
    p50_ms: float
    p99_ms: float
    cpu_ms: float
    """The servers' CPU per reach."""
    all_cpu_ms: float
    """Everything's CPU per reach: the servers', the database's and the load client's."""
    cores_busy: float
    """CPU seconds a second of everything together: the cores the run kept busy."""
    cores_idle: float
    """The machine's cores left idle meanwhile."""
    clean: bool
    """Nothing lost, duplicated or missing, every session finished, every watcher served."""


def print_figures(devices: list[ReferenceDevice], wall_s: float, spent: Spent) -> Figures:
    round_trips_ms = 1000 * np.array([r.round_trip_s for d in devices for r in d.acknowledged])
    reaches = len(round_trips_ms)
    p50, p99 = np.percentile(round_trips_ms, [50, 99])
    print(
        f"{reaches} reaches in {wall_s:.1f} s: {reaches / wall_s:.0f} reaches/s;"
        f" round trip p50 {p50:.1f} ms, p99 {p99:.1f} ms, max {round_trips_ms.max():.0f} ms"
    )
    cpu_ms = 1000 * spent.servers / reaches
    print(f"server CPU {cpu_ms:.2f} ms per reach: at most {1000 / cpu_ms:.0f} reaches/s per core")
    total_s = spent.servers + spent.database + spent.client
    all_ms = 1000 * total_s / reaches
    database = f", PostgreSQL {1000 * spent.database / reaches:.2f} ms" if spent.database else ""
    print(
        f"all CPU {all_ms:.2f} ms per reach (servers {cpu_ms:.2f} ms{database},"
        f" load client {1000 * spent.client / reaches:.2f} ms): {total_s / wall_s:.2f} cores"
        f" busy, {spent.idle / wall_s:.2f} idle; {os.cpu_count()} cores allow at most"
        f" {1000 * (os.cpu_count() or 1) / all_ms:.0f} reaches/s"
    )
    return Figures(
        reaches,
        reaches / wall_s,
        float(p50),
        float(p99),
        cpu_ms,
        all_ms,
        total_s / wall_s,
        spent.idle / wall_s,
        clean=False,
    )


@contextlib.contextmanager
def database(kind: str) -> Iterator[tuple[str | None, int | None]]:
    """(None, None) for a SQLite file per server folder; else a fresh throw-away PostgreSQL's
    URL and its server's process id (its backends are that process's children)."""
    if kind == "sqlite":
        yield None, None
        return
    from backend.local.localpostgres import PostgresServer

    server = PostgresServer()
    try:
        server.start()
        yield server.create_database(), server.pid
    finally:
        server.stop()


def loadtest(args: argparse.Namespace) -> int:
    if args.soak:
        return soak.run(args)
    if args.floor:
        floor.run()
        return 0
    if args.goals:
        return goals.run(args, run)
    measured = run(args)
    return 0 if measured is not None and measured.clean else 1


def run(args: argparse.Namespace) -> Figures | None:
    """One load as `args` say, printed as it goes; None when it timed out."""
    kind = "postgresql" if args.processes > 1 else args.database
    with (
        tempfile.TemporaryDirectory(prefix="synergyfit-loadtest-") as folder,
        database(kind) as (url, postgres),
    ):
        root = Path(folder)
        servers = [
            LocalServer(root, database_url=url, name=f"server-{k}") for k in range(args.processes)
        ]
        try:
            for server in servers:  # one after the other: the first makes the signing key
                server.start()
            clinic = servers[0].clinic()
            sessions = [
                clinic.connected_session(
                    f"LOAD-{i:04d}",
                    args.reaches,
                    personalizer=args.personalizer,
                    stop_when_confident=False,
                )
                for i in range(args.sessions)
            ]
            token = clinic.http.headers["Authorization"].split()[1]
            watched = range(min(args.watch, args.sessions))
            dashboards = [
                Dashboard(servers[(i + 1) % len(servers)].url, sessions[i][0], token)
                for i in watched
            ]
            viewers = [Viewer(view_socket(clinic, sessions[i][0])) for i in watched]
            clinic.close()
            print(
                f"{args.sessions} connected sessions × {args.reaches} reaches on"
                f" {len(servers)} server process(es) over {kind}"
                f" (pace {args.pace} s; personalizer {args.personalizer or 'default'};"
                f" {len(dashboards)} dashboards and 3D viewers watching)",
                flush=True,
            )
            cpu = CPU([s.process.pid for s in servers], postgres)
            devices, wall_s = asyncio.run(
                run_flooded([s.url for s in servers], sessions, args, dashboards, viewers)
            )
            spent = cpu.spent()
        except TimeoutError:
            print(f"loadtest: not done after {args.timeout:.0f} s", file=sys.stderr)
            return None
        finally:
            for server in servers:
                server.stop()
        measured = print_figures(devices, wall_s, spent)
        acknowledged = {
            session_id: [r.iteration for r in d.acknowledged]
            for d, (session_id, _) in zip(devices, sessions, strict=True)
        }
        check = check_database(servers[0].database_url, acknowledged, args.reaches)
    print(
        f"database: {check.rows} rows, {check.lost} lost, {check.duplicated} duplicated,"
        f" {check.gaps} sessions with gaps, {check.unfinished} unfinished"
    )
    watched_ok = sum(d.in_order_without_gaps(args.reaches) for d in dashboards)
    viewed = sum(v.messages > 1 for v in viewers)  # the shared scene's, then their own
    if dashboards:
        print(
            f"dashboards: {watched_ok} of {len(dashboards)} saw every iteration once, in order"
            f" ({sum(d.reconnects for d in dashboards)} reconnects)"
        )
        print(
            f"3D viewers: {viewed} of {len(viewers)} were sent their scene:"
            f" {sum(v.messages for v in viewers)} messages,"
            f" {sum(v.megabytes for v in viewers):.1f} MB"
        )
    clean = check.lost == check.duplicated == check.gaps == check.unfinished == 0
    return dataclasses.replace(measured, clean=clean and watched_ok == viewed == len(dashboards))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sessions", type=int, default=100, choices=range(1, 1001), metavar="N")
    parser.add_argument("--reaches", type=int, default=50, choices=range(1, 1001), metavar="R")
    parser.add_argument(
        "--pace", type=float, default=0.0, help="seconds each device waits before a reach"
    )
    parser.add_argument("--personalizer", help="default: the product's default")
    parser.add_argument(
        "--processes",
        type=int,
        default=1,
        choices=range(1, 17),
        metavar="P",
        help="server processes (more than one: over PostgreSQL)",
    )
    parser.add_argument("--database", choices=("sqlite", "postgresql"), default="sqlite")
    parser.add_argument(
        "--watch",
        type=int,
        default=0,
        metavar="K",
        help="dashboards and 3D viewers watching the first K",
    )
    parser.add_argument(
        "--timeout", type=float, default=600.0, help="give up after this many seconds"
    )
    parser.add_argument(
        "--sign-in-flood",
        type=int,
        default=0,
        metavar="N",
        help="meanwhile, N clients signing in with wrong passwords (default 0: none)",
    )
    parser.add_argument(
        "--soak",
        type=int,
        default=0,
        metavar="N",
        help="instead: N sessions' whole lives, reporting the server's memory and descriptors",
    )
    parser.add_argument(
        "--concurrency", type=int, default=20, metavar="C", help="--soak: sessions at a time"
    )
    parser.add_argument(
        "--watch-every",
        type=int,
        default=5,
        metavar="W",
        help="--soak: a dashboard and a 3D viewer on every W-th session while it runs",
    )
    parser.add_argument(
        "--floor",
        action="store_true",
        help="instead: the machine's floor (a bare durable SQLite commit, a bare WebSocket echo)",
    )
    parser.add_argument(
        "--goals",
        action="store_true",
        help="instead: the floor, then each of the live path's goals measured, in a table",
    )
    parser.set_defaults(handler=loadtest)
