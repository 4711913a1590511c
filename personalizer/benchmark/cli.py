"""`synergyfit benchmark`: the benchmark library's results, formatted as tables or JSON.

``--json`` prints ``{"settings": …, "results": [one `metrics.Summary` per row], "speed": […],
"warm_start": [one `warm_start.WarmStart` per row]}``; each ``speed`` entry (grey-box, and
the default personalizer) holds the seconds for ``speed_subjects`` × ``iterations``
vectorised, the extrapolated seconds for the same through the scalar `update` loop, and
their ratio.
"""

import argparse
import dataclasses
import json
import sys

from tqdm import tqdm

from personalizer import registry
from personalizer.benchmark import tables
from personalizer.benchmark.plot import plot
from personalizer.benchmark.speed import measure_speed
from personalizer.benchmark.suite import (
    HARD_RATIO,
    names,
    run_suite,
    scenario_groups,
    subject_groups,
)
from personalizer.benchmark.verdict_tuning import format_candidates, tune
from personalizer.benchmark.warm_start import format_warm_start, warm_start
from personalizer.scenarios import HELD_OUT, SCENARIOS


def _list(value: str | None) -> list[str]:
    return [] if not value else value.split(",")


def _progress(jobs: list) -> tqdm:
    return tqdm(jobs, desc="sessions", unit="group", disable=None, file=sys.stderr)


def benchmark(args: argparse.Namespace) -> int:
    try:
        chosen = names(args.personalizers)
        subjects = _list(args.subjects if args.subjects or args.scenarios else "A,B")
        groups = subject_groups(
            subjects,
            people=args.population,
            seeds=args.seeds,
            population_seeds=args.population_seeds,
            seed=args.seed,
            iterations=args.iterations,
            hard_ratio=args.hard_ratio,
        )
        if args.scenarios:
            picked = None if args.scenarios == "all" else _list(args.scenarios)
            groups += scenario_groups(
                picked,
                population_seed=args.scenario_seed,
                people=args.population,
                seeds=args.population_seeds,
                seed=args.seed,
            )
    except ValueError as error:
        raise SystemExit(str(error)) from error
    noise_scales = [float(s) for s in _list(args.noise_scales)] or [args.noise_scale]
    if args.tune_verdict:
        print(format_candidates(tune(groups, noise_scales)))
        return 0
    rows = run_suite(groups, chosen, noise_scales, _progress)
    speed = [
        measure_speed(name, subjects=args.speed_subjects, iterations=args.iterations)
        for name in dict.fromkeys(("grey-box", registry.DEFAULT))
        if args.speed_subjects
    ]
    warm = (
        warm_start(
            [n for n in chosen if n in registry.TUNINGS],
            population_seed=args.scenario_seed,
            people=args.population,
            seeds=args.population_seeds,
            seed=args.seed,
        )
        if args.warm_start
        else []
    )
    if args.plot:
        plot(
            args.plot,
            iterations=args.iterations,
            seeds=args.seeds,
            noise_scale=noise_scales[0],
            seed=args.seed,
        )
    if args.json:
        settings = {k: v for k, v in vars(args).items() if k != "handler"}
        out = {
            "settings": settings,
            "results": [dataclasses.asdict(r) for r in rows],
            "speed": speed,
            "warm_start": [dataclasses.asdict(r) for r in warm],
        }
        print(json.dumps(out, indent=2))
        return 0
    for noise_scale in noise_scales:
        at_noise = [r for r in rows if r.noise_scale == noise_scale]
        lengths = sorted({g.iterations for g in groups})
        print(tables.heading("/".join(map(str, lengths)), noise_scale, args.seed))
        print(tables.format_table(at_noise))
        print(
            f"\nverdicts ({tables.verdict_rule()}), stopping when confident, noise × {noise_scale}"
        )
        print(tables.format_verdicts(at_noise))
        matrix = tables.format_matrix(at_noise, noise_scale)
        if matrix:
            print(matrix)
    for goal in (tables.format_goal(rows), tables.format_scenario_goals(rows)):
        if goal:
            print(goal)
    if warm:
        print(format_warm_start(warm))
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
        "--subjects",
        help="comma list of A, B, population, held-out (default A,B without --scenarios)",
    )
    parser.add_argument(
        "--scenarios", help=f"comma list of scenarios, or all: {', '.join(SCENARIOS)}"
    )
    parser.add_argument(
        "--scenario-seed",
        type=int,
        default=HELD_OUT,
        help="population seed of the scenarios and the warm start (1: tuning, 2: held-out)",
    )
    parser.add_argument(
        "--personalizers",
        default=",".join([*registry.TUNINGS, "oracle"]),
        help="comma list of names (default: all, and the oracle)",
    )
    parser.add_argument("--seeds", type=int, default=200, help="sessions per subject A, B")
    parser.add_argument(
        "--population-seeds", type=int, default=10, help="sessions per population person"
    )
    parser.add_argument(
        "--iterations", type=int, default=150, help="reaches per session (A, B, speed, plot)"
    )
    parser.add_argument("--noise-scale", type=float, default=1.0, help="multiplies every σ")
    parser.add_argument(
        "--noise-scales", help="comma list of noise scales, each reported (e.g. 1,0.5)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise")
    parser.add_argument("--population", type=int, default=100, help="people per population")
    parser.add_argument(
        "--hard-ratio",
        type=float,
        default=HARD_RATIO,
        help="σ/|λ0| from which a population person counts as hard (B: 0.23)",
    )
    parser.add_argument(
        "--tune-verdict",
        action="store_true",
        help="only score the verdict's candidate thresholds on these groups (tuning seeds!)",
    )
    parser.add_argument(
        "--warm-start",
        action="store_true",
        help="also the warm-start study (sessions from an accepted θ)",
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
