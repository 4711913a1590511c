"""The benchmark's rows as text tables (what `synergyfit benchmark` prints)."""

import numpy as np

from personalizer import registry, verdict
from personalizer.benchmark.metrics import BAND, Summary
from personalizer.benchmark.suite import ORACLE

GOAL = {"within": 0.95, "settle_iteration": 30, "regret_ratio": 2.0}
"""The default personalizer's goal on the held-out population at the subjects' own noise."""


def _settle(value: float | None) -> str:
    return "never" if value is None else f"{value:.0f}"


def _ratio(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f}×"


def _share(value: float | None) -> str:
    return "—" if value is None else f"{value:.1%}"


def _by_group(rows: list[Summary], header: str, line) -> str:
    lines = []
    for subject in dict.fromkeys(r.subject for r in rows):
        lines += [f"\nsubject {subject}", header]
        lines += [line(r) for r in rows if r.subject == subject]
    return "\n".join(lines)


def format_table(rows: list[Summary]) -> str:
    """Per group: finding θ*, its cost, the uncertainty's coverage and the safety limits."""
    header = (
        f"{'personalizer':<16} {'runs':>6} {'within±0.1':>10} {'settle@':>8} "
        f"{'|θ̂−θ*|':>8} {'regret':>9} {'÷oracle':>8} {'regret p90':>10} {'cover±2sd':>9} "
        f"{'max|Δθ|':>8} {'out':>4}"
    )
    return _by_group(
        rows,
        header,
        lambda r: (
            f"{r.personalizer:<16} {r.runs:>6} {r.within:>10.1%} {_settle(r.settle_iteration):>8} "
            f"{r.final_error:>8.3f} {r.regret:>9.0f} {_ratio(r.regret_ratio):>8} "
            f"{r.regret_p90:>10.0f} {_share(r.coverage):>9} {r.max_step:>8.3f} "
            f"{r.out_of_range:>4}"
        ),
    )


def format_verdicts(rows: list[Summary]) -> str:
    """Per group: how often the verdict says converged, how often it is then right, and what
    stopping when confident gives against running every planned reach."""
    header = (
        f"{'personalizer':<16} {'runs':>6} {'converged':>9} {'precision':>9} "
        f"{'stop@':>6} {'within@stop':>11} {'within@end':>10}"
    )
    return _by_group(
        [r for r in rows if r.personalizer != ORACLE],
        header,
        lambda r: (
            f"{r.personalizer:<16} {r.runs:>6} {r.converged:>9.1%} {_share(r.precision):>9} "
            f"{r.stop_reach:>6.0f} {r.within_at_stop:>11.1%} {r.within:>10.1%}"
        ),
    )


def _meets(row: Summary) -> dict[str, bool]:
    return {
        "within": row.within >= GOAL["within"],
        "settle_iteration": row.settle_iteration is not None
        and row.settle_iteration <= GOAL["settle_iteration"],
        "regret_ratio": row.regret_ratio is not None and row.regret_ratio <= GOAL["regret_ratio"],
    }


def _ahead(row: Summary, other: Summary) -> bool:
    """Better than `other` on within, settling and regret, all three."""
    settle = row.settle_iteration if row.settle_iteration is not None else np.inf
    other_settle = other.settle_iteration if other.settle_iteration is not None else np.inf
    return row.within > other.within and settle < other_settle and row.regret < other.regret


def format_goal(rows: list[Summary]) -> str:
    """The goal, row by row, on the held-out population at each subject's own noise."""
    held_out = [
        r
        for r in rows
        if r.subject.startswith("held-out") and "hard" not in r.subject and r.noise_scale == 1
    ]
    if not held_out:
        return ""
    reference = next((r for r in held_out if r.personalizer == "bo-limited"), None)
    lines = [
        f"\ngoal on {held_out[0].subject}, own noise: within ≥ 95 %, settled by "
        "reach 30, regret ≤ 2× the oracle's, and ahead of bo-limited on all three",
        f"{'personalizer':<16} {'within':>12} {'settle':>12} {'regret':>12} {'> bo-limited':>13}",
    ]
    for r in held_out:
        if r.personalizer == ORACLE:
            continue
        ok = _meets(r)
        ahead = "—" if reference is None or r is reference else _ahead(r, reference)
        cells = [
            f"{'met' if ok['within'] else 'no'} {r.within:.1%}",
            f"{'met' if ok['settle_iteration'] else 'no'} {_settle(r.settle_iteration)}",
            f"{'met' if ok['regret_ratio'] else 'no'} {_ratio(r.regret_ratio)}",
        ]
        verdict = ahead if isinstance(ahead, str) else ("yes" if ahead else "no")
        lines.append(
            f"{r.personalizer:<16} {cells[0]:>12} {cells[1]:>12} {cells[2]:>12} {verdict:>13}"
        )
    return "\n".join(lines)


def heading(iterations: str, noise_scale: float, seed: int) -> str:
    return (
        f"\n== {iterations} reaches per session, noise × {noise_scale}, band ±{BAND}, seed {seed}"
    )


def verdict_rule() -> str:
    rule = verdict.DEFAULT
    return f"converged: {rule}; stop after {rule.confirm} converged in a row"


def _scenario(row: Summary) -> str:
    return row.subject.split(" (")[0]


def format_scenario_goals(rows: list[Summary], personalizer: str = registry.DEFAULT) -> str:
    """The scenario goals for `personalizer`, per scenario row at the subjects' own noise."""
    own = [r for r in rows if r.noise_scale == 1 and " (" in r.subject and "hard" not in r.subject]
    mine = {_scenario(r): r for r in own if r.personalizer == personalizer}
    reference = {_scenario(r): r for r in own if r.personalizer == "bo-limited"}
    if not mine:
        return ""
    stationary = mine.get("stationary")
    floors = {"jump": 0.8, "drift": 0.75, "slow-10": 0.8}
    lines = [
        f"\nscenario goals for {personalizer}, own noise: coverage 90–98 %, θ in range and "
        "|Δθ| ≤ 0.1, ≥ bo-limited on within and regret; stationary ≥ 95 %, settle ≤ 30, "
        "regret ≤ 3×; scaled/offset within 2 pp of stationary; jump ≥ 80 %, drift ≥ 75 %, "
        "slow-10 ≥ 80 %",
        f"{'scenario':<14} {'within':>14} {'coverage':>14} {'limits':>7} {'vs bo-limited':>14}",
    ]
    for name, r in mine.items():
        if name == "stationary":
            ok = r.within >= 0.95 and _meets(r)["settle_iteration"]
            ok = ok and r.regret_ratio is not None and r.regret_ratio <= 3
        elif name in ("scale-0.1", "scale-10", "offset") and stationary is not None:
            ok = abs(r.within - stationary.within) <= 0.02
        else:
            ok = r.within >= floors[name] if name in floors else None
        status = "" if ok is None else "met " if ok else "no "
        covered = r.coverage is not None and 0.9 <= r.coverage <= 0.98
        limits = r.out_of_range == 0 and r.max_step <= 0.1 + 1e-9
        other = reference.get(name)
        ahead = (
            "—"
            if other is None
            else ("yes" if r.within >= other.within and r.regret <= other.regret else "no")
        )
        lines.append(
            f"{name:<14} {status + f'{r.within:.1%}':>14} "
            f"{('met ' if covered else 'no ') + _share(r.coverage):>14} "
            f"{'met' if limits else 'no':>7} {ahead:>14}"
        )
    return "\n".join(lines)


def format_matrix(rows: list[Summary], noise_scale: float = 1.0) -> str:
    """The suite at a glance: one line per group, a column per personalizer, of
    within ±0.1 · regret ÷ oracle (· 2-sd coverage where the personalizer reports one)."""
    rows = [r for r in rows if r.noise_scale == noise_scale and "hard" not in r.subject]
    groups = list(dict.fromkeys(r.subject for r in rows))
    names = [n for n in dict.fromkeys(r.personalizer for r in rows) if n != ORACLE]
    if len(groups) < 2:
        return ""
    cell = {(r.subject, r.personalizer): r for r in rows}
    width = max(len(n) for n in names) + 2
    lines = [
        f"\nat a glance, noise × {noise_scale}: within ±{BAND} · regret ÷ oracle (· 2-sd coverage)",
        f"{'group':<16}" + "".join(f"{n:>{max(width, 22)}}" for n in names),
    ]
    for group in groups:
        cells = []
        for n in names:
            r = cell.get((group, n))
            text = "" if r is None else f"{r.within:.0%} · {_ratio(r.regret_ratio)}"
            if r is not None and r.coverage is not None:
                text += f" · {r.coverage:.0%}"
            cells.append(f"{text:>{max(width, 22)}}")
        lines.append(f"{group.split(' (')[0][:16]:<16}" + "".join(cells))
    return "\n".join(lines)
