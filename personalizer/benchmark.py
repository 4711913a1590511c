"""`synergyfit benchmark`: closed-loop sessions on simulated patients, summarised.

For each subject group, noise level and personalizer, sessions (each its own noise) are run
vectorised, and summarised over sessions:

- ``within``: fraction of sessions whose final θ̂ is within ±``BAND`` of θ*;
- ``settle_iteration``: median reach from which θ̂ enters the band and stays (None when
  more than half never settle);
- ``final_error``: median final |θ̂ − θ*|;
- ``regret`` / ``regret_p90``: median / 90th percentile of Σ_i (u(θ*) − u(θ_i)) over the
  applied θ_i, on the noise-free preference map (score·reaches);
- ``regret_ratio``: ``regret`` over the oracle's in the same group and noise (None without
  an oracle row);
- ``max_step``: largest |θ_{i+1} − θ_i| of any session.

Groups: subjects ``A`` and ``B`` (``--seeds`` sessions each), the tuning ``population`` and
the ``held-out`` population (``--population-seeds`` sessions per person). Each population is
also reported for its hard part alone: people whose noise is large for their curvature,
σ/|λ0| ≥ ``--hard-ratio`` (B has 0.23). ``oracle`` (see `personalizer.oracle`) is a reference
row built from each patient's θ*, not a personalizer.

``--json`` prints ``{"settings": …, "results": [one object per row, fields above plus
subject, personalizer, runs, noise_scale], "speed": […]}``; each ``speed`` entry (grey-box,
and the default personalizer) holds the seconds for ``speed_subjects`` × ``iterations``
vectorised, the extrapolated seconds for the same through the scalar `update` loop, and
their ratio.
"""

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from personalizer import oracle, registry
from personalizer.patients import SUBJECTS, GreyBoxPatient, Subject, population
from personalizer.simulate import Trajectory, run, run_batch

BAND = 0.1
"""θ units: a session has found θ* when θ̂ is this close."""
ORACLE = "oracle"
GOAL = {"within": 0.95, "settle_iteration": 30, "regret_ratio": 2.0}
"""Issue 8's goal on the held-out population at the subjects' own noise."""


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
    noise_scale: float = 1.0
    regret_ratio: float | None = None


def summarise(
    subject: str,
    personalizer: str,
    patient: GreyBoxPatient,
    traj: Trajectory,
    theta_0: float | np.ndarray,
    noise_scale: float = 1.0,
) -> Summary:
    """One row; `theta_0` is the estimate before the first update (per session or shared)."""
    theta_star = patient.theta_star
    first = np.broadcast_to(np.asarray(theta_0, dtype=float), theta_star.shape)
    estimates = np.vstack([first, traj.theta_hat])[:-1]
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
        noise_scale=noise_scale,
    )


def hard_ratio(subject: Subject) -> float:
    """σ/|λ0|: the person's noise against their curvature (θ units; B: 0.23, A: 0.11)."""
    return subject.sigma / abs(subject.lam[0])


def subject_groups(
    names: Sequence[str], people: int, people_seed: int, held_out_seed: int = 2
) -> dict[str, list[Subject]]:
    groups = {}
    for name in names:
        if name in SUBJECTS:
            groups[name] = [SUBJECTS[name]]
        elif name == "population":
            groups[f"population({people}, seed={people_seed})"] = population(people, people_seed)
        elif name == "held-out":
            label = f"held-out population({people}, seed={held_out_seed})"
            groups[label] = population(people, held_out_seed)
        else:
            raise SystemExit(f"unknown subject {name!r}: use A, B, population or held-out")
    return groups


def initial_estimate(name: str, patient: GreyBoxPatient) -> np.ndarray:
    """θ̂ before the first update: what the algorithm's initial state says."""
    if name == ORACLE:
        return patient.theta_star
    algorithm, settings = registry.TUNINGS[name]
    return algorithm.initial_state(settings, len(patient.subjects)).theta_hat


def run_group(
    subjects: list[Subject],
    name: str,
    seeds: int,
    iterations: int,
    noise_scale: float,
    seed: int,
) -> tuple[GreyBoxPatient, Trajectory]:
    """`seeds` sessions of every subject with personalizer `name` (or the oracle)."""
    patient = GreyBoxPatient([s for s in subjects for _ in range(seeds)], seed, noise_scale)
    sessions = GreyBoxPatient(patient.subjects, seed, noise_scale)
    if name == ORACLE:
        return patient, oracle.run(sessions, iterations=iterations)
    return patient, run_batch(sessions, *registry.TUNINGS[name], iterations)


def _part(traj: Trajectory, columns: np.ndarray) -> Trajectory:
    return Trajectory(
        **{f.name: getattr(traj, f.name)[:, columns] for f in dataclasses.fields(traj)}
    )


def measure_speed(
    name: str, subjects: int, iterations: int, sample: int = 50
) -> dict[str, float | str]:
    """Seconds for `subjects` × `iterations` of personalizer `name` vectorised vs. its scalar
    `update()` loop (timed on a `sample` of them, extrapolated), measured side by side."""
    people = population(subjects, seed=0)
    algorithm, settings = registry.TUNINGS[name]
    start = time.perf_counter()
    run_batch(GreyBoxPatient(people, seed=0), algorithm, settings, iterations)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    for k, person in enumerate(people[:sample]):
        run(GreyBoxPatient(person, seed=k), algorithm(settings), iterations)
    scalar = (time.perf_counter() - start) * subjects / sample
    return {
        "personalizer": name,
        "speed_subjects": subjects,
        "iterations": iterations,
        "vectorised_s": vectorised,
        "scalar_extrapolated_s": scalar,
        "ratio": scalar / vectorised,
    }


def format_table(rows: list[Summary]) -> str:
    header = (
        f"{'personalizer':<16} {'runs':>6} {'within±0.1':>10} {'settle@':>8} "
        f"{'|θ̂−θ*|':>8} {'regret':>9} {'÷oracle':>8} {'regret p90':>10} {'max|Δθ|':>8}"
    )
    lines = []
    for subject in dict.fromkeys(r.subject for r in rows):
        lines += [f"\nsubject {subject}", header]
        for r in (r for r in rows if r.subject == subject):
            settle = "never" if r.settle_iteration is None else f"{r.settle_iteration:.0f}"
            ratio = "—" if r.regret_ratio is None else f"{r.regret_ratio:.1f}×"
            lines.append(
                f"{r.personalizer:<16} {r.runs:>6} {r.within:>10.1%} {settle:>8} "
                f"{r.final_error:>8.3f} {r.regret:>9.0f} {ratio:>8} {r.regret_p90:>10.0f} "
                f"{r.max_step:>8.3f}"
            )
    return "\n".join(lines)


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
    """Issue 8's goal, row by row, on the held-out population at each subject's own noise."""
    held_out = [
        r
        for r in rows
        if r.subject.startswith("held-out") and "hard" not in r.subject and r.noise_scale == 1
    ]
    if not held_out:
        return ""
    reference = next((r for r in held_out if r.personalizer == "bo-limited"), None)
    lines = [
        f"\ngoal (issue 8) on {held_out[0].subject}, own noise: within ≥ 95 %, settled by "
        "reach 30, regret ≤ 2× the oracle's, and ahead of bo-limited on all three",
        f"{'personalizer':<16} {'within':>12} {'settle':>12} {'regret':>12} {'> bo-limited':>13}",
    ]
    for r in held_out:
        if r.personalizer == ORACLE:
            continue
        ok = _meets(r)
        settle = "never" if r.settle_iteration is None else f"{r.settle_iteration:.0f}"
        ratio = "—" if r.regret_ratio is None else f"{r.regret_ratio:.1f}×"
        ahead = "—" if reference is None or r is reference else _ahead(r, reference)
        cells = [
            f"{'met' if ok['within'] else 'no'} {r.within:.1%}",
            f"{'met' if ok['settle_iteration'] else 'no'} {settle}",
            f"{'met' if ok['regret_ratio'] else 'no'} {ratio}",
        ]
        verdict = ahead if isinstance(ahead, str) else ("yes" if ahead else "no")
        lines.append(
            f"{r.personalizer:<16} {cells[0]:>12} {cells[1]:>12} {cells[2]:>12} {verdict:>13}"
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


def _rows(
    group: str,
    subjects: list[Subject],
    name: str,
    seeds: int,
    args: argparse.Namespace,
    noise_scale: float,
) -> list[Summary]:
    """The group's row, and its hard part's when the group is a population."""
    patient, traj = run_group(subjects, name, seeds, args.iterations, noise_scale, args.seed)
    first = initial_estimate(name, patient)
    rows = [summarise(group, name, patient, traj, first, noise_scale)]
    if len(subjects) > 1:
        hard = np.array([hard_ratio(s) >= args.hard_ratio for s in patient.subjects])
        people = sum(hard_ratio(s) >= args.hard_ratio for s in subjects)
        if hard.any():
            label = f"{group}, hard part: σ/|λ0| ≥ {args.hard_ratio} ({people} people)"
            part = GreyBoxPatient([s for s, h in zip(patient.subjects, hard, strict=True) if h])
            rows.append(summarise(label, name, part, _part(traj, hard), first[hard], noise_scale))
    return rows


def _with_ratios(rows: list[Summary]) -> list[Summary]:
    floor = {(r.subject, r.noise_scale): r.regret for r in rows if r.personalizer == ORACLE}
    return [
        dataclasses.replace(r, regret_ratio=r.regret / floor[r.subject, r.noise_scale])
        if (r.subject, r.noise_scale) in floor and floor[r.subject, r.noise_scale] > 0
        else r
        for r in rows
    ]


def benchmark(args: argparse.Namespace) -> int:
    groups = subject_groups(
        args.subjects.split(","), args.population, args.population_seed, args.held_out_seed
    )
    names = args.personalizers.split(",")
    for name in names:
        if name not in registry.TUNINGS and name != ORACLE:
            raise SystemExit(
                f"unknown personalizer {name!r}; use {sorted(registry.TUNINGS)} or {ORACLE}"
            )
    noise_scales = (
        [float(s) for s in args.noise_scales.split(",")]
        if args.noise_scales
        else [args.noise_scale]
    )
    rows = []
    jobs = [(s, g, n) for s in noise_scales for g in groups for n in names]
    for noise_scale, group, name in tqdm(
        jobs, desc="sessions", unit="group", disable=None, file=sys.stderr
    ):
        seeds = args.seeds if len(groups[group]) == 1 else args.population_seeds
        rows += _rows(group, groups[group], name, seeds, args, noise_scale)
    rows = _with_ratios(rows)
    speed = [
        measure_speed(name, args.speed_subjects, args.iterations)
        for name in dict.fromkeys(("grey-box", registry.DEFAULT))
        if args.speed_subjects
    ]
    if args.plot:
        plot(args.plot, args.iterations, args.seeds, noise_scales[0], args.seed)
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
    for noise_scale in noise_scales:
        print(
            f"\n== {args.iterations} reaches per session, noise × {noise_scale}, "
            f"band ±{BAND}, seed {args.seed}"
        )
        print(format_table([r for r in rows if r.noise_scale == noise_scale]))
    goal = format_goal(rows)
    if goal:
        print(goal)
    for measured in speed:
        print(
            f"\nspeed ({measured['personalizer']}): {measured['speed_subjects']} subjects × "
            f"{measured['iterations']} reaches: vectorised {measured['vectorised_s']:.2f} s, "
            f"scalar update() loop {measured['scalar_extrapolated_s']:.1f} s (extrapolated), "
            f"{measured['ratio']:.0f}× faster"
        )
    if args.plot:
        print(f"plot: {args.plot}")
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--subjects", default="A,B", help="comma list of A, B, population, held-out"
    )
    parser.add_argument(
        "--personalizers",
        default=",".join([*registry.TUNINGS, ORACLE]),
        help="comma list of names (default: all, and the oracle)",
    )
    parser.add_argument("--seeds", type=int, default=200, help="sessions per subject A, B")
    parser.add_argument(
        "--population-seeds", type=int, default=10, help="sessions per population person"
    )
    parser.add_argument("--iterations", type=int, default=150, help="reaches per session")
    parser.add_argument("--noise-scale", type=float, default=1.0, help="multiplies every σ")
    parser.add_argument(
        "--noise-scales", help="comma list of noise scales, each reported (e.g. 1,0.5)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise")
    parser.add_argument("--population", type=int, default=100, help="people per population")
    parser.add_argument("--population-seed", type=int, default=1, help="the tuning population")
    parser.add_argument("--held-out-seed", type=int, default=2, help="the held-out population")
    parser.add_argument(
        "--hard-ratio",
        type=float,
        default=0.2,
        help="σ/|λ0| from which a population person counts as hard (B: 0.23)",
    )
    parser.add_argument(
        "--speed-subjects",
        type=int,
        default=10_000,
        help="subjects in the speed measurements of grey-box and the default (0: skip them)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")
    parser.add_argument("--plot", metavar="FILE.png", help="draw θ and score for A and B")
    parser.set_defaults(handler=benchmark)
