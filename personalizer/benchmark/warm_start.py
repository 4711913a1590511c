"""The warm start: a new session that starts from the patient's accepted θ.

Simulated patients of the held-out population come back with an accepted θ from an earlier
session, and a new session runs with it as its `Prior` (θ_0 = the accepted θ, sd `PRIOR_SD`)
("warm") or as a fresh session from the default θ_0 ("cold"):

- ``right``: the accepted θ was right, θ* + U(−0.05, 0.05);
- ``moved``: θ* has moved by `MOVED` since: the accepted θ is θ* ∓ 0.3 + U(−0.05, 0.05)
  (either sign, cut to the safe range).

Per personalizer, case and start: ``kept``, the share of sessions whose applied θ stays within
±`KEEP` of the accepted θ over the first `KEEP_REACHES` reaches (goal ≥ 95 % when right);
``first_converged``, the median reach at which the verdict is first ``converged`` (None when
most sessions never are); ``within``, the share ending within ±0.1 of θ* (still found).
"""

import dataclasses

import numpy as np

from personalizer import base, registry, verdict
from personalizer.benchmark.metrics import BAND
from personalizer.benchmark.suite import probe_amplitude, sessions
from personalizer.scenarios import HELD_OUT, SCENARIOS

PRIOR_SD = 0.05
"""θ units: sd of an accepted θ (a converged verdict's 95 % interval is within ±0.1)."""
MOVED = 0.3
KEEP = 0.15
KEEP_REACHES = 30


@dataclasses.dataclass(frozen=True)
class WarmStart:
    personalizer: str
    uses_prior: bool
    case: str
    """right or moved."""
    start: str
    """warm (with the prior) or cold (a fresh session)."""
    runs: int
    kept: float
    first_converged: float | None
    within: float


def accepted_theta(theta_star: np.ndarray, case: str, seed: int) -> np.ndarray:
    """The accepted θ of each session's patient, for `case` right or moved."""
    rng = np.random.default_rng([seed, 11])
    jitter = rng.uniform(-0.05, 0.05, len(theta_star))
    sign = np.where(rng.random(len(theta_star)) < 0.5, -1.0, 1.0)
    moved = MOVED * sign if case == "moved" else 0.0
    return np.clip(theta_star - moved + jitter, 0.8, 2.4)


def warm_start(
    personalizers: list[str],
    *,
    population_seed: int = HELD_OUT,
    people: int = 100,
    seeds: int = 10,
    seed: int = 0,
    noise_scale: float = 1.0,
    iterations: int = 150,
) -> list[WarmStart]:
    """Every personalizer, case and start on the same sessions of the stationary population."""
    scenario = SCENARIOS["stationary"]

    def fresh_patients():  # the same sessions each time, their noise from its start
        return scenario.patient(
            population_seed, people=people, seeds=seeds, noise_seed=seed, noise_scale=noise_scale
        )

    rows = []
    for name in personalizers:
        for case in ("right", "moved"):
            accepted = accepted_theta(fresh_patients().theta_star, case, seed)
            for start in ("warm", "cold"):
                patients = fresh_patients()
                priors = [base.Prior(float(t), PRIOR_SD) for t in accepted]
                traj = sessions(patients, name, iterations, priors if start == "warm" else None)
                e = verdict.evidence(
                    traj.theta_hat,
                    traj.uncertainty,
                    traj.theta,
                    traj.score,
                    probe_amplitude=probe_amplitude(name),
                )
                converged = e.verdict == 1
                first = np.where(converged.any(axis=0), np.argmax(converged, axis=0) + 1, np.inf)
                median_first = float(np.median(first))
                kept = np.abs(traj.theta[:KEEP_REACHES] - accepted).max(axis=0) <= KEEP
                rows.append(
                    WarmStart(
                        personalizer=name,
                        uses_prior=registry.TUNINGS[name][0].uses_prior,
                        case=case,
                        start=start,
                        runs=len(accepted),
                        kept=float(np.mean(kept)),
                        first_converged=median_first if np.isfinite(median_first) else None,
                        within=float(
                            np.mean(np.abs(traj.theta_hat[-1] - traj.theta_star[-1]) <= BAND)
                        ),
                    )
                )
    return rows


def format_warm_start(rows: list[WarmStart]) -> str:
    header = (
        f"{'personalizer':<16} {'prior':>6} {'case':>6} {'start':>5} {'runs':>5} "
        f"{'θ kept ±0.15':>12} {'converged@':>10} {'within±0.1':>10}"
    )
    lines = [
        f"\nwarm start: θ applied within ±{KEEP} of the accepted θ over the first "
        f"{KEEP_REACHES} reaches, first converged verdict, found at the end",
        header,
    ]
    for r in rows:
        first = "never" if r.first_converged is None else f"{r.first_converged:.0f}"
        prior = "uses" if r.uses_prior else "starts"
        lines.append(
            f"{r.personalizer:<16} {prior:>6} {r.case:>6} {r.start:>5} {r.runs:>5} "
            f"{r.kept:>12.1%} {first:>10} {r.within:>10.1%}"
        )
    return "\n".join(lines)
