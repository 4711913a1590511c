"""`synergyfit loadtest --goals`: the live path's goals, each measured, with the floor beside.

Runs the machine's floor (`floor`), then one load per goal, one after the other on the same
machine, and prints a table: the goal, the figure measured, and whether it is met. A load
that loses, repeats or leaves out a reach, or leaves a watcher unserved, fails its goal
whatever its speed. Figures from a machine with other work on it are slower than the
machine's own: the load average is printed before and after.
"""

import argparse
import os
from collections.abc import Callable
from typing import TYPE_CHECKING

from backend.clients import floor

if TYPE_CHECKING:
    from backend.clients.loadtest import Figures

CPU_LOAD = {"sessions": 10, "reaches": 100}
TAIL_LOAD = {"sessions": 100, "reaches": 20, "pace": 1.0, "watch": 10}
THROUGHPUT_LOAD = {"sessions": 100, "reaches": 20}
PROCESSES_LOAD = {"sessions": 20, "reaches": 50, "database": "postgresql"}
"""Run on 1, 2 and, where the machine has the cores, 4 processes."""


def processes_bound(one: "Figures", processes: int, cores: int) -> float:
    """The most `processes` server processes can do, as a multiple of what `one` did: each
    process adds at most its own reaches, and every reach costs the CPU it cost in `one`
    (the servers', PostgreSQL's and the load client's), of which `cores` give no more."""
    return min(float(processes), cores / one.cores_busy)


def tail_floor(base: floor.Floor) -> str:
    """The paced goal's floor: the echo's tail, and a durable commit's alone at its rate."""
    return (
        f"floor: the echo's p99 {base.echo_p99_ms:.1f} ms; a durable commit alone"
        f" p99 {base.paced_commit.p99_ms:.1f} ms, max {base.paced_commit.max_ms:.1f} ms"
        f" ({floor.PACED_PER_S} a second)"
    )


def _load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def run(args: argparse.Namespace, load: Callable[[argparse.Namespace], object]) -> int:
    """Every goal's load through `load` (`loadtest.run`); 0 when every load ran clean."""
    rows: list[tuple[str, bool, str]] = []
    unclean: list[dict[str, object]] = []

    def measured(options: dict[str, object]):
        given = {"pace": 0.0, "watch": 0, "processes": 1, "database": "sqlite"} | options
        print(f"\nloadtest {' '.join(f'--{k} {v}' for k, v in given.items())}", flush=True)
        figures = load(argparse.Namespace(**(vars(args) | given)))
        if figures is None or not figures.clean:
            unclean.append(options)
            rows.append((f"the load {options} ran clean", False, "it did not: see above"))
            return None
        return figures

    print(f"load average {_load_average()}; {os.cpu_count()} cores")
    base = floor.run()
    if cpu := measured(CPU_LOAD):
        rows.append(
            (
                "≤ 1.2 ms of server CPU a reach, 10 devices back to back",
                cpu.cpu_ms <= 1.2,
                f"{cpu.cpu_ms:.2f} ms; floor: a commit {base.commit_cpu_ms:.2f} ms"
                f" + a WebSocket message {base.echo_cpu_ms:.3f} ms",
            )
        )
    if tail := measured(TAIL_LOAD):
        rows.append(
            (
                "p99 < 25 ms, 100 devices × 1 reach/s, 10 dashboards and 10 3D viewers",
                tail.p99_ms < 25,
                f"p99 {tail.p99_ms:.1f} ms; {tail_floor(base)}",
            )
        )
    if fast := measured(THROUGHPUT_LOAD):
        rows.append(
            (
                "≥ 600 reaches/s, 100 devices back to back",
                fast.reaches_per_s >= 600,
                f"{fast.reaches_per_s:.0f} reaches/s;"
                f" floor: {1000 / base.commit_wall_ms:.0f} serial durable commits/s",
            )
        )
    cores = os.cpu_count() or 1
    counts = (1, 2, 4) if cores >= 4 else (1, 2)
    scaled = {n: measured(PROCESSES_LOAD | {"processes": n}) for n in counts}
    for n, want in ((2, 1.7), (4, 3.0)):
        goal = f"PostgreSQL, {n} processes ≥ {want}× one"
        if n not in scaled:
            rows.append((goal, False, f"not measured: this machine has {os.cpu_count()} cores"))
        elif (one := scaled[1]) and (many := scaled[n]):
            ratio = many.reaches_per_s / one.reaches_per_s
            rows.append(
                (
                    goal,
                    ratio >= want,
                    f"{ratio:.2f}×: {one.reaches_per_s:.0f} → {many.reaches_per_s:.0f}/s;"
                    f" floor: at most {processes_bound(one, n, cores):.2f}×"
                    f" ({one.all_cpu_ms:.2f} ms of CPU a reach in all, servers, PostgreSQL and"
                    f" client: one process kept {one.cores_busy:.2f} cores busy,"
                    f" {one.cores_idle:.2f} idle); at the {many.all_cpu_ms:.2f} ms a reach of"
                    f" {n} processes, at most"
                    f" {1000 * cores / many.all_cpu_ms / one.reaches_per_s:.2f}×",
                )
            )
    print(f"\nload average {_load_average()}")
    width = max(len(goal) for goal, _, _ in rows)
    for goal, met, figure in rows:
        print(f"{goal:<{width}}  {'met    ' if met else 'NOT met'}  {figure}")
    return 1 if unclean else 0
