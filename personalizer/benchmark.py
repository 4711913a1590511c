"""`synergyfit benchmark`: closed-loop sessions on simulated patients, summarised.

For each subject group and personalizer, `seeds` sessions (each its own noise) are run
vectorised, and summarised over sessions:

- ``within``: fraction of sessions whose final θ̂ is within ±``BAND`` of θ*;
- ``settle_iteration``: median reach from which θ̂ enters the band and stays (None when
  more than half never settle);
- ``final_error``: median final |θ̂ − θ*|;
- ``regret`` / ``regret_p90``: median / 90th percentile of Σ_i (u(θ*) − u(θ_i)) over the
  applied θ_i, on the noise-free preference map (score·reaches);
- ``max_step``: largest |θ_{i+1} − θ_i| of any session.

``--json`` prints ``{"settings": …, "results": [one object per row, fields above plus
subject, personalizer, runs], "speed": {…}}``; ``speed`` holds the seconds for
``speed_subjects`` × ``iterations`` vectorised, the extrapolated seconds for the same through
the scalar `update` loop, and their ratio.
"""

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from personalizer import registry
from personalizer.patients import SUBJECTS, GreyBoxPatient, Subject, population
from personalizer.simulate import Trajectory, run, run_batch

BAND = 0.1
"""θ units: a session has found θ* when θ̂ is this close."""


@dataclasses.dataclass(frozen=True)
class Summary:
    subject: str
    personalizer: str
    runs: int
    within: float
    settle_iteration: float | None
    final_error: float
    regret: float
    regret_p90: float
    max_step: float


def summarise(
    subject: str, personalizer: str, patient: GreyBoxPatient, traj: Trajectory, theta_0: float
) -> Summary:
    theta_star = patient.theta_star
    estimates = np.vstack([np.full(len(theta_star), theta_0), traj.theta_hat])[:-1]
    outside = np.abs(estimates - theta_star) > BAND
    final_error = np.abs(traj.theta_hat[-1] - theta_star)
    # the reach after the last one outside the band; a session ending outside never settled
    last_outside = np.where(outside.any(axis=0), len(outside) - np.argmax(outside[::-1], 0), 0)
    settle = np.where(final_error <= BAND, last_outside + 1, np.inf)
    regret = (patient.preference(theta_star) - patient.preference(traj.theta)).sum(axis=0)
    median_settle = float(np.median(settle))
    return Summary(
        subject=subject,
        personalizer=personalizer,
        runs=len(theta_star),
        within=float(np.mean(final_error <= BAND)),
        settle_iteration=median_settle if np.isfinite(median_settle) else None,
        final_error=float(np.median(final_error)),
        regret=float(np.median(regret)),
        regret_p90=float(np.percentile(regret, 90)),
        max_step=float(np.abs(np.diff(traj.theta, axis=0)).max()),
    )


def subject_groups(names: Sequence[str], people: int, people_seed: int) -> dict[str, list]:
    groups = {}
    for name in names:
        if name in SUBJECTS:
            groups[name] = [SUBJECTS[name]]
        elif name == "population":
            groups[f"population({people}, seed={people_seed})"] = population(people, people_seed)
        else:
            raise SystemExit(f"unknown subject {name!r}: use A, B or population")
    return groups


def run_group(
    subjects: list[Subject],
    name: str,
    seeds: int,
    iterations: int,
    noise_scale: float,
    seed: int,
) -> tuple[GreyBoxPatient, Trajectory]:
    tuning = registry.TUNINGS[name]
    patient = GreyBoxPatient([s for s in subjects for _ in range(seeds)], seed, noise_scale)
    return patient, run_batch(
        GreyBoxPatient(patient.subjects, seed, noise_scale), *tuning, iterations
    )


def measure_speed(subjects: int, iterations: int, sample: int = 100) -> dict[str, float]:
    """Seconds for `subjects` × `iterations` vectorised vs. the scalar loop (a sample)."""
    people = population(subjects, seed=0)
    algorithm, settings = registry.TUNINGS[registry.DEFAULT]
    start = time.perf_counter()
    run_batch(GreyBoxPatient(people, seed=0), algorithm, settings, iterations)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    for k, person in enumerate(people[:sample]):
        run(GreyBoxPatient(person, seed=k), algorithm(settings), iterations)
    scalar = (time.perf_counter() - start) * subjects / sample
    return {
        "speed_subjects": subjects,
        "iterations": iterations,
        "vectorised_s": vectorised,
        "scalar_extrapolated_s": scalar,
        "ratio": scalar / vectorised,
    }


def format_table(rows: list[Summary]) -> str:
    header = (
        f"{'personalizer':<12} {'runs':>6} {'within±0.1':>10} {'settle@':>8} "
        f"{'|θ̂−θ*|':>8} {'regret':>9} {'regret p90':>10} {'max|Δθ|':>8}"
    )
    lines = []
    for subject in dict.fromkeys(r.subject for r in rows):
        lines += [f"\nsubject {subject}", header]
        for r in (r for r in rows if r.subject == subject):
            settle = "never" if r.settle_iteration is None else f"{r.settle_iteration:.0f}"
            lines.append(
                f"{r.personalizer:<12} {r.runs:>6} {r.within:>10.1%} {settle:>8} "
                f"{r.final_error:>8.3f} {r.regret:>9.0f} {r.regret_p90:>10.0f} {r.max_step:>8.3f}"
            )
    return "\n".join(lines)


def plot(path: str, iterations: int, seeds: int, noise_scale: float, seed: int) -> None:
    """θ and score over reaches for subjects A and B, every personalizer (paper Figs. 9-10)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, constrained_layout=True)
    reaches = np.arange(1, iterations + 1)
    for col, name in enumerate(("A", "B")):
        subject = SUBJECTS[name]
        for personalizer in registry.TUNINGS:
            _, traj = run_group([subject], personalizer, seeds, iterations, noise_scale, seed)
            (line,) = axes[1, col].plot(
                reaches, np.median(traj.theta_hat, axis=1), label=f"{personalizer}: median θ̂"
            )
            axes[1, col].fill_between(
                reaches,
                *np.percentile(traj.theta_hat, [10, 90], axis=1),
                color=line.get_color(),
                alpha=0.15,
            )
            axes[0, col].plot(
                reaches,
                np.median(traj.score, axis=1),
                color=line.get_color(),
                label=f"{personalizer}: median score",
            )
        axes[1, col].axhline(subject.theta_star, color="k", ls="--", lw=1, label="θ*")
        axes[0, col].axhline(
            subject.preference(subject.theta_star), color="k", ls="--", lw=1, label="u(θ*)"
        )
        axes[0, col].set_title(f"subject {name} — {seeds} sessions, noise × {noise_scale}")
        axes[1, col].set_xlabel("reach")
        axes[0, col].set_ylabel("score J")
        axes[1, col].set_ylabel("synergy θ̂ (band: 10–90 %)")
        axes[1, col].set_ylim(0.8, 2.4)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    fig.savefig(path, dpi=120)


def benchmark(args: argparse.Namespace) -> int:
    groups = subject_groups(args.subjects.split(","), args.population, args.population_seed)
    names = args.personalizers.split(",")
    for name in names:
        if name not in registry.TUNINGS:
            raise SystemExit(f"unknown personalizer {name!r}; use {sorted(registry.TUNINGS)}")
    rows = []
    jobs = [(g, n) for g in groups for n in names]
    for group, name in tqdm(jobs, desc="sessions", unit="group", disable=None, file=sys.stderr):
        patient, traj = run_group(
            groups[group], name, args.seeds, args.iterations, args.noise_scale, args.seed
        )
        rows.append(summarise(group, name, patient, traj, registry.TUNINGS[name][1].theta_0))
    speed = measure_speed(args.speed_subjects, args.iterations) if args.speed_subjects else None
    if args.plot:
        plot(args.plot, args.iterations, args.seeds, args.noise_scale, args.seed)
    if args.json:
        settings = {k: v for k, v in vars(args).items() if k != "handler"}
        print(
            json.dumps(
                {
                    "settings": settings,
                    "results": [dataclasses.asdict(r) for r in rows],
                    "speed": speed,
                },
                indent=2,
            )
        )
        return 0
    print(
        f"{args.iterations} reaches per session, noise × {args.noise_scale}, "
        f"band ±{BAND}, seed {args.seed}"
    )
    print(format_table(rows))
    if speed:
        print(
            f"\nspeed: {speed['speed_subjects']} subjects × {speed['iterations']} reaches: "
            f"vectorised {speed['vectorised_s']:.2f} s, scalar update() loop "
            f"{speed['scalar_extrapolated_s']:.1f} s (extrapolated), "
            f"{speed['ratio']:.0f}× faster"
        )
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--subjects", default="A,B", help="comma list of A, B, population")
    parser.add_argument(
        "--personalizers",
        default=",".join(registry.TUNINGS),
        help="comma list of names (default: all)",
    )
    parser.add_argument("--seeds", type=int, default=200, help="sessions per subject")
    parser.add_argument("--iterations", type=int, default=150, help="reaches per session")
    parser.add_argument("--noise-scale", type=float, default=1.0, help="multiplies every σ")
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise")
    parser.add_argument("--population", type=int, default=100, help="people in 'population'")
    parser.add_argument("--population-seed", type=int, default=1)
    parser.add_argument(
        "--speed-subjects",
        type=int,
        default=10_000,
        help="subjects in the speed measurement (0: skip it)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")
    parser.add_argument("--plot", metavar="FILE.png", help="draw θ and score for A and B")
    parser.set_defaults(handler=benchmark)
