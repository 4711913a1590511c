"""Choosing the verdict's thresholds (`verdict.Rule`) by their precision on tuning sessions.

The sessions of each group (and noise scale) are run once; every candidate rule is then
evaluated on them. A rule is admissible when in every group at least `PRECISION` of the
sessions it calls `converged` end within ±0.1 of θ* (the clinical bar), by a margin of one
standard error of that share (so that it holds on other populations, not only on these; a
group where it calls none does not count against it); among the admissible rules the one that
calls the most sessions converged, pooled over the groups, wins.
Use it on tuning populations only (`synergyfit benchmark --tune-verdict --scenario-seed 1`).
"""

import dataclasses
import itertools
from collections.abc import Sequence

import numpy as np

from personalizer import registry, verdict
from personalizer.benchmark.metrics import BAND
from personalizer.benchmark.suite import Group, probe_amplitude, sessions

PRECISION = 0.95
GRID = tuple(
    verdict.Rule(window, tolerance, half_width)
    for window, tolerance, half_width in itertools.product(
        (15, 25, 40), (0.03, 0.05, 0.08), (0.06, 0.08, 0.1, 0.12, 0.15, 0.2)
    )
)


@dataclasses.dataclass(frozen=True)
class Candidate:
    rule: verdict.Rule
    converged: float
    """Pooled share of sessions whose final verdict is converged."""
    precision: float | None
    """Pooled precision (None: converged in none)."""
    worst_precision: float | None
    """The lowest precision over the groups (None: converged in none)."""
    worst_group: str | None
    worst_margin: float | None
    """The lowest precision minus its standard error over the groups."""

    @property
    def admissible(self) -> bool:
        return self.worst_margin is None or self.worst_margin >= PRECISION


def tune(
    groups: Sequence[Group],
    noise_scales: Sequence[float] = (1.0,),
    personalizer: str = registry.DEFAULT,
    rules: Sequence[verdict.Rule] = GRID,
) -> list[Candidate]:
    """Every rule scored on the groups' sessions, the best admissible first."""
    runs = []
    for group, noise in itertools.product(groups, noise_scales):
        traj = sessions(group.patients(noise), personalizer, group.iterations)
        within = np.abs(traj.theta_hat[-1] - traj.theta_star[-1]) <= BAND
        runs.append((f"{group.label} × {noise}", traj, within))
    probe = probe_amplitude(personalizer)
    candidates = []
    for rule in rules:
        called, right, precisions, margins = [], [], {}, {}
        for label, traj, within in runs:
            e = verdict.evidence(
                traj.theta_hat,
                traj.uncertainty,
                traj.theta,
                traj.score,
                probe_amplitude=probe,
                rule=rule,
            )
            converged = e.verdict[-1] == 1
            called.append(converged)
            right.append(within[converged])
            if converged.any():
                p = float(np.mean(within[converged]))
                precisions[label] = p
                margins[label] = p - np.sqrt(p * (1 - p) / converged.sum())
        worst = min(precisions, key=precisions.get) if precisions else None
        pooled = np.concatenate(right)
        candidates.append(
            Candidate(
                rule,
                float(np.mean(np.concatenate(called))),
                float(np.mean(pooled)) if len(pooled) else None,
                precisions[worst] if worst else None,
                worst,
                min(margins.values()) if margins else None,
            )
        )
    return sorted(candidates, key=lambda c: (not c.admissible, -c.converged))


def format_candidates(candidates: list[Candidate], top: int = 15) -> str:
    lines = [
        f"\nverdict thresholds on these sessions (admissible: precision − 1 SE ≥ {PRECISION:.0%} "
        "in every group; best first)",
        f"{'window':>6} {'settle±':>7} {'95%±':>5} {'converged':>9} {'precision':>9} "
        f"{'worst':>7}  group",
    ]
    for c in candidates[:top]:
        pooled = "—" if c.precision is None else f"{c.precision:.1%}"
        worst = "—" if c.worst_precision is None else f"{c.worst_precision:.1%}"
        lines.append(
            f"{c.rule.window:>6} {c.rule.settle_tolerance:>7} {c.rule.confident_half_width:>5} "
            f"{c.converged:>9.1%} {pooled:>9} {worst:>7}  {c.worst_group or ''}"
        )
    return "\n".join(lines)
