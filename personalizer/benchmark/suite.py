"""Running the benchmark: groups of simulated sessions, every personalizer, summarised.

A `Group` is a labelled way to make the simulated patients of many sessions at a noise
level. `run_suite(groups, personalizers, noise_scales)` runs every personalizer (and the
oracle) on the same sessions of each group through the one closed-loop driver and returns one
`Summary` row each, with the regret ratios to the oracle::

    from personalizer.benchmark import run_suite, scenario_groups
    rows = run_suite(scenario_groups(["stationary", "jump"]), ["bayes-quadratic", "oracle"])
"""

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from personalizer import base, registry, task
from personalizer.benchmark.metrics import Summary, summarise, with_ratios
from personalizer.oracle import Oracle, OracleSettings
from personalizer.patients import SUBJECTS, GreyBoxPatient, Subject
from personalizer.scenarios import FAMILIES, HELD_OUT, SCENARIOS, TUNING, WARM_PRIOR_SD
from personalizer.simulate import Batched, Trajectory, drive

ORACLE = "oracle"
HARD_RATIO = 0.2
"""σ/|λ0| from which a population person counts as hard (B has 0.23, A 0.11)."""


@dataclasses.dataclass(frozen=True)
class Group:
    label: str
    patients: Callable[[float], Any]
    """The sessions' patients at a noise scale (a fresh, seeded set on every call)."""
    iterations: int = 150
    hard_ratio: float | None = None
    """Also report the sessions of people with σ/|λ0| ≥ this (None: not a population)."""
    theta_range: tuple[float, float] = (task.THETA_MIN, task.THETA_MAX)
    """The session range every personalizer (and the oracle) is run in."""
    warm: bool = False
    """Whether each session starts from its patients' `accepted` θ as a `base.Prior`."""


def names(personalizers: str | Iterable[str] | None = None) -> list[str]:
    """Personalizer names, checked (None: every registered one and the oracle)."""
    if personalizers is None:
        return [*registry.TUNINGS, ORACLE]
    chosen = personalizers.split(",") if isinstance(personalizers, str) else list(personalizers)
    for name in chosen:
        if name not in registry.TUNINGS and name != ORACLE:
            raise ValueError(f"unknown personalizer {name!r}; use {sorted(registry.TUNINGS)}")
    return chosen


def probe_amplitude(name: str) -> float:
    """How far personalizer `name`'s own probe moves θ from θ̂ (0: none)."""
    if name == ORACLE:
        return 0.0
    return getattr(registry.TUNINGS[name][1], "dither_amplitude", 0.0)


def sessions(
    patients: Any,
    name: str,
    iterations: int,
    priors: Sequence[base.Prior] | None = None,
    theta_range: tuple[float, float] = (task.THETA_MIN, task.THETA_MAX),
) -> Trajectory:
    """Every session of `patients` with personalizer `name` (or the oracle) in `theta_range`,
    each started from its `priors` if given (the oracle only starts at their θ)."""
    lo, hi = theta_range
    if name == ORACLE:
        start = None if priors is None else np.array([p.theta for p in priors])
        oracle = Oracle(patients, OracleSettings(theta_min=lo, theta_max=hi), start)
        return drive(patients, oracle, iterations)
    algorithm, settings = registry.TUNINGS[name]
    settings = dataclasses.replace(settings, theta_min=lo, theta_max=hi)
    return drive(patients, Batched(algorithm, settings, len(patients.subjects), priors), iterations)


def subject_group(name: str, *, seeds: int = 200, seed: int = 0, iterations: int = 150) -> Group:
    """`seeds` sessions of the paper's subject A or B."""
    subject = SUBJECTS[name]
    return Group(name, lambda noise: GreyBoxPatient([subject] * seeds, seed, noise), iterations)


def scenario_group(
    name: str,
    population_seed: int = HELD_OUT,
    *,
    people: int = 100,
    seeds: int = 10,
    seed: int = 0,
    label: str | None = None,
    hard_ratio: float = HARD_RATIO,
) -> Group:
    """`seeds` sessions of each of `people` people of scenario `name` (`scenarios`)."""
    scenario = SCENARIOS[name]
    which = {TUNING: "tuning", HELD_OUT: "held-out"}.get(population_seed, "population")
    return Group(
        label or f"{name} ({which} {people}×{seeds}, seed={population_seed})",
        lambda noise: scenario.patient(
            population_seed, people=people, seeds=seeds, noise_seed=seed, noise_scale=noise
        ),
        scenario.iterations,
        hard_ratio if name == "stationary" else None,
        scenario.theta_range,
        getattr(scenario, "warm", False),
    )


def subject_groups(
    chosen: Sequence[str],
    *,
    people: int = 100,
    seeds: int = 200,
    population_seeds: int = 10,
    seed: int = 0,
    iterations: int = 150,
    hard_ratio: float = HARD_RATIO,
) -> list[Group]:
    """A, B, ``population`` (the tuning population) and ``held-out`` by name."""
    groups = []
    for name in chosen:
        if name in SUBJECTS:
            groups.append(subject_group(name, seeds=seeds, seed=seed, iterations=iterations))
        elif name in ("population", "held-out"):
            population_seed = TUNING if name == "population" else HELD_OUT
            prefix = "" if name == "population" else "held-out "
            label = f"{prefix}population({people}, seed={population_seed})"
            groups.append(
                scenario_group(
                    "stationary",
                    population_seed,
                    people=people,
                    seeds=population_seeds,
                    seed=seed,
                    label=label,
                    hard_ratio=hard_ratio,
                )
            )
        else:
            raise ValueError(f"unknown subject {name!r}: use A, B, population or held-out")
    return groups


def scenario_groups(
    chosen: Sequence[str] | None = None,
    *,
    population_seed: int = HELD_OUT,
    people: int = 100,
    seeds: int = 10,
    seed: int = 0,
) -> list[Group]:
    """The chosen scenarios (None: all of them; a family's name: its scenarios) as groups,
    each once."""
    chosen = list(SCENARIOS) if chosen is None else chosen
    chosen = list(
        dict.fromkeys(scenario for name in chosen for scenario in FAMILIES.get(name, [name]))
    )
    for name in chosen:
        if name not in SCENARIOS:
            raise ValueError(f"unknown scenario {name!r}; use {list(SCENARIOS)}")
    return [
        scenario_group(name, population_seed, people=people, seeds=seeds, seed=seed)
        for name in chosen
    ]


def hard_ratio(subject: Subject) -> float:
    """σ/|λ0|: the person's noise against their curvature (θ units; B: 0.23, A: 0.11)."""
    return subject.sigma / abs(subject.lam[0])


def group_sessions(group: Group, name: str, noise_scale: float) -> tuple[Any, Trajectory]:
    """The group's patients at `noise_scale` and their sessions with personalizer `name`, in
    the group's range, warm-started from the patients' accepted θ where the group is warm."""
    patients = group.patients(noise_scale)
    priors = None
    if group.warm:
        priors = [base.Prior(float(t), WARM_PRIOR_SD) for t in patients.accepted]
    return patients, sessions(patients, name, group.iterations, priors, group.theta_range)


def group_rows(group: Group, name: str, noise_scale: float) -> list[Summary]:
    """The group's row for personalizer `name`, and its hard part's when it has one."""
    patients, traj = group_sessions(group, name, noise_scale)
    probe = probe_amplitude(name)
    rows = [summarise(group.label, name, traj, noise_scale, probe, group.theta_range)]
    if group.hard_ratio is not None:
        hard = np.array([hard_ratio(s) >= group.hard_ratio for s in patients.subjects])
        if hard.any():
            people = len({s for s, h in zip(patients.subjects, hard, strict=True) if h})
            label = f"{group.label}, hard part: σ/|λ0| ≥ {group.hard_ratio} ({people} people)"
            rows.append(
                summarise(label, name, traj.columns(hard), noise_scale, probe, group.theta_range)
            )
    return rows


def run_suite(
    groups: Sequence[Group],
    personalizers: str | Iterable[str] | None = None,
    noise_scales: Sequence[float] = (1.0,),
    progress: Callable[[Iterable[Any]], Iterable[Any]] = iter,
) -> list[Summary]:
    """Every group × personalizer × noise scale, one row each (plus hard parts), with the
    regret ratios to the oracle where it was run. `progress` wraps the jobs (e.g. tqdm)."""
    jobs = [(s, g, n) for s in noise_scales for g in groups for n in names(personalizers)]
    rows = [row for s, g, n in progress(jobs) for row in group_rows(g, n, s)]
    return with_ratios(rows, ORACLE)
