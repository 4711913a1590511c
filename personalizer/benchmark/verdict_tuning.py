"""Choosing the verdict's thresholds (`verdict.Rule`) by their precision on tuning sessions.

The sessions of each group (and noise scale) are run once, as the suite runs them (the
group's range, warm-started where the group is); the rules' common evidence is computed
once per group and every candidate rule then reads it (`verdict.under`). Per group a rule
has a **precision** (of the sessions it calls `converged`, the share that end within ±0.1 of
θ*, the clinical bar) and a **recall** (of the sessions that end within ±0.1, the share it
calls `converged`). It *holds* a group when its precision less one standard error of that
share is at least `PRECISION` (so that it holds on other populations, not only on these), or
when it calls none there. A rule is *useful* when it calls converged at least `MIN_RECALL`
of the sessions that end within ±0.1, pooled over the groups: the stop when confident and the
warm start act on `converged`, and a verdict that almost never says it gives them nothing
(on the tuning scenarios the rules that hold more groups than the useful ones buy it with
half-widths below 0.1, calling a small share of the right sessions). Rules are ranked useful
first, then by their
**shortfall**, the sum over the groups of how far their precision less one SE falls below
`PRECISION` (a count of the groups failed would turn on a point either side of the bar in
a group where the rule calls a handful), then by the share of sessions they call converged:
the first holds everywhere if any useful rule of the grid does.
Use it on tuning populations only (`synergyfit benchmark --tune-verdict --scenario-seed 1`).
"""

import dataclasses
import itertools
from collections.abc import Sequence

import numpy as np

from personalizer import registry, verdict
from personalizer.benchmark.metrics import BAND, stops
from personalizer.benchmark.suite import Group, group_sessions, probe_amplitude

PRECISION = 0.95
MIN_RECALL = 0.25
"""Pooled share of the right sessions a useful rule calls converged."""
MOVE_REACHES = 60
"""Reaches over which a session's move of θ̂ is read beside its verdict (`GroupScore`)."""
GRID = tuple(
    verdict.Rule(window, tolerance, half_width, recent_z=recent_z)
    for window, tolerance, half_width, recent_z in itertools.product(
        (15, 25, 40), (0.03, 0.05, 0.08), (0.06, 0.08, 0.1, 0.12, 0.15, 0.2), (np.inf, 4, 3, 2)
    )
)


@dataclasses.dataclass(frozen=True)
class GroupScore:
    """One rule on one group's sessions (final verdicts)."""

    group: str
    sessions: int
    within: float
    """Share of the sessions ending within ±0.1 of θ*, whatever the verdict."""
    converged: float
    """Share of the sessions called converged."""
    precision: float | None
    """Of those, the share within ±0.1 (None: none called)."""
    recall: float | None
    """Of the sessions within ±0.1, the share called converged (None: none within)."""
    margin: float | None
    """Precision less one standard error (None: none called)."""
    sd: tuple[float | None, float | None] = (None, None)
    """Median final sd of θ̂ of the right and of the wrong converged sessions (None: none)."""
    moved: tuple[float | None, float | None] = (None, None)
    """Median |θ̂ move| over the last `MOVE_REACHES` of the right and of the wrong converged
    sessions: whether the wrong calls are any less settled than the right ones."""
    stop_reach: float | None = None
    """Median reach at which a session that stops when confident ends (`verdict.stopped`;
    the planned count when it never is)."""
    within_at_stop: float | None = None
    """Share of the sessions within ±0.1 of θ* at that reach."""

    @property
    def holds(self) -> bool:
        return self.margin is None or self.margin >= PRECISION


@dataclasses.dataclass(frozen=True)
class Candidate:
    rule: verdict.Rule
    groups: tuple[GroupScore, ...]
    converged: float
    """Pooled share of sessions whose final verdict is converged."""
    precision: float | None
    """Pooled precision (None: converged in none)."""
    recall: float | None
    """Pooled share of the sessions within ±0.1 that are called converged."""

    @property
    def failing(self) -> list[str]:
        """The groups where the rule does not hold the bar."""
        return [g.group for g in self.groups if not g.holds]

    @property
    def admissible(self) -> bool:
        return not self.failing

    @property
    def shortfall(self) -> float:
        """Σ over the groups of max(0, `PRECISION` − precision less one SE)."""
        return sum(max(0.0, PRECISION - g.margin) for g in self.groups if g.margin is not None)

    @property
    def useful(self) -> bool:
        return self.recall is not None and self.recall >= MIN_RECALL

    @property
    def worst(self) -> GroupScore | None:
        """The group of lowest precision (None: converged in none)."""
        scored = [g for g in self.groups if g.precision is not None]
        return min(scored, key=lambda g: g.precision) if scored else None


def _median(values: np.ndarray) -> float | None:
    return float(np.median(values)) if len(values) else None


def _score(
    label: str,
    converged: np.ndarray,
    within: np.ndarray,
    sd: np.ndarray | None = None,
    moved: np.ndarray | None = None,
) -> GroupScore:
    called = int(converged.sum())
    precision = float(np.mean(within[converged])) if called else None
    margin = None
    if precision is not None:
        margin = precision - np.sqrt(precision * (1 - precision) / called)
    right, wrong = converged & within, converged & ~within
    return GroupScore(
        label,
        len(within),
        float(np.mean(within)),
        float(np.mean(converged)),
        precision,
        float(np.mean(converged[within])) if within.any() else None,
        margin,
        (None, None) if sd is None else (_median(sd[right]), _median(sd[wrong])),
        (None, None) if moved is None else (_median(moved[right]), _median(moved[wrong])),
    )


def _stop(score: GroupScore, verdicts: np.ndarray, error: np.ndarray, rule: verdict.Rule):
    """`score` with where the sessions stop when confident under `rule`, and how many are
    then within ±0.1 of θ*."""
    stop, at_stop = stops(verdicts, error, rule)
    return dataclasses.replace(
        score, stop_reach=float(np.median(stop + 1)), within_at_stop=float(np.mean(at_stop))
    )


def tune(
    groups: Sequence[Group],
    noise_scales: Sequence[float] = (1.0,),
    personalizer: str = registry.DEFAULT,
    rules: Sequence[verdict.Rule] = GRID,
) -> list[Candidate]:
    """Every rule scored on the groups' sessions, best first (module doc)."""
    runs = []
    probe = probe_amplitude(personalizer)
    for group, noise in itertools.product(groups, noise_scales):
        _, traj = group_sessions(group, personalizer, noise)
        error = np.abs(traj.theta_hat - traj.theta_star)
        within = error[-1] <= BAND
        lo, hi = group.theta_range
        e = verdict.evidence(
            traj.theta_hat,
            traj.uncertainty,
            traj.theta,
            traj.score,
            probe_amplitude=probe,
            theta_min=lo,
            theta_max=hi,
        )
        moved = np.abs(traj.theta_hat[-1] - traj.theta_hat[-min(MOVE_REACHES, len(e.theta))])
        runs.append((f"{group.label} × {noise}", e, error, moved))
    candidates = []
    for rule in rules:
        scores, called, right = [], [], []
        for label, e, error, moved in runs:
            verdicts = verdict.under(e, rule).verdict
            converged, within = verdicts[-1] == 1, error[-1] <= BAND
            score = _score(label, converged, within, e.sd[-1], moved)
            scores.append(_stop(score, verdicts, error, rule))
            called.append(converged)
            right.append(within)
        pooled = _score("pooled", np.concatenate(called), np.concatenate(right))
        candidates.append(
            Candidate(rule, tuple(scores), pooled.converged, pooled.precision, pooled.recall)
        )
    return sorted(candidates, key=lambda c: (not c.useful, c.shortfall, -c.converged))


def _share(value: float | None) -> str:
    return "—" if value is None else f"{value:.1%}"


def _pair(values: tuple[float | None, float | None]) -> str:
    return "/".join("—" if v is None else f"{v:.3f}" for v in values)


def format_groups(candidate: Candidate, title: str) -> str:
    """One rule's figures, group by group: with the sd and the move of θ̂ over the last
    `MOVE_REACHES` reaches of its right and its wrong converged sessions (medians), and where
    the sessions stop when confident (median reach, the share within ±0.1 there)."""
    lines = [
        f"\n{title}: {candidate.rule}",
        f"{'sessions':>8} {'within':>7} {'converged':>9} {'precision':>9} {'recall':>7} "
        f"{'holds':>5} {'sd right/wrong':>14} {'moved right/wrong':>17} {'stop@':>5} "
        f"{'within@stop':>11}  group",
    ]
    for g in candidate.groups:
        lines.append(
            f"{g.sessions:>8} {g.within:>7.1%} {g.converged:>9.1%} {_share(g.precision):>9} "
            f"{_share(g.recall):>7} {'yes' if g.holds else 'no':>5} {_pair(g.sd):>14} "
            f"{_pair(g.moved):>17} {g.stop_reach:>5.0f} {_share(g.within_at_stop):>11}  "
            f"{g.group}"
        )
    return "\n".join(lines)


def format_candidates(candidates: list[Candidate], top: int = 15) -> str:
    lines = [
        f"\nverdict thresholds on these sessions (a rule holds a group when its precision − 1 SE "
        f"≥ {PRECISION:.0%} there; useful rules, calling ≥ {MIN_RECALL:.0%} of the right "
        "sessions converged, first; then the least shortfall below it, summed over the groups; "
        "then most converged)",
        f"{'window':>6} {'settle±':>7} {'95%±':>5} {'recent':>6} {'converged':>9} {'precision':>9} "
        f"{'recall':>7} {'worst':>7} {'fails':>5} {'short':>5}  worst group",
    ]
    for c in candidates[:top]:
        worst = c.worst
        lines.append(
            f"{c.rule.window:>6} {c.rule.settle_tolerance:>7} {c.rule.confident_half_width:>5} "
            f"{c.rule.recent_z:>6} "
            f"{c.converged:>9.1%} {_share(c.precision):>9} {_share(c.recall):>7} "
            f"{_share(worst and worst.precision):>7} {len(c.failing):>5} {c.shortfall:>5.2f}  "
            f"{worst.group if worst else ''}"
        )
    lines.append(format_groups(candidates[0], "the first rule"))
    product = next((c for c in candidates if c.rule == verdict.DEFAULT), None)
    if product is not None and product is not candidates[0]:
        lines.append(format_groups(product, "the product's rule (verdict.DEFAULT)"))
    return "\n".join(lines)
