"""How often the report map's 95 % interval for θ* covers the patient's θ*, and how wide it is.

    PYTHONPATH=. python scripts/measure_map_coverage.py --sessions 100

Runs seeded closed-loop sessions (150 reaches; `--sessions` each) of every case below, fits
`personalizer.preference_map` to each session's (θ applied, score) pairs as the reports and
`synergyfit analyse` do, and prints per case: the share of sessions given an interval, the
share of those whose interval covers θ*, the share of all sessions covered (no interval
counts as not covered), and the interval's median width and 90th centile. The cases are the
paper's subject A at its own noise (σ = 16.8, relative degree 1, as in the report's test),
the stationary scenario's held-out population (quadratic maps, adaptation lags of its own),
and the realistic family's held-out people (bathtub maps, noise that grows with the cost,
learning; relative degree 0, and 1 in `realistic-lag`), each with the personalizers named.
"""

import argparse
import time

import numpy as np

from personalizer import SUBJECTS, GreyBoxPatient, preference_map
from personalizer.benchmark.suite import sessions
from personalizer.scenarios import HELD_OUT, SCENARIOS

PERSONALIZERS = ("bayes-quadratic", "bayes-local", "bayes-evidence")
CASES = ("A", "stationary", "realistic", "realistic-lag")


def patients(case: str, count: int, seed: int):
    """`count` sessions of `case` (fresh, seeded), and the θ range they are run in."""
    if case == "A":
        return GreyBoxPatient([SUBJECTS["A"]] * count, seed=seed), (0.8, 2.4)
    scenario = SCENARIOS[case]
    patient = scenario.patient(HELD_OUT, people=count, seeds=1, noise_seed=seed)
    return patient, scenario.theta_range


def coverage(case: str, name: str, count: int, seed: int, reaches: int) -> dict[str, float]:
    patient, theta_range = patients(case, count, seed)
    star = np.array(patient.theta_star, dtype=float)
    traj = sessions(patient, name, reaches, None, theta_range)
    given, covered, widths = 0, 0, []
    for k in range(count):
        fitted = preference_map.fit(traj.theta[:, k], traj.score[:, k])
        interval = None if fitted is None else fitted.theta_star_interval
        if interval is None:
            continue
        low, high = interval
        given += 1
        covered += low <= star[k] <= high
        widths.append(high - low)
    return {
        "given": given / count,
        "covers": covered / given if given else float("nan"),
        "covers_all": covered / count,
        "width": float(np.median(widths)) if widths else float("nan"),
        "width_90": float(np.percentile(widths, 90)) if widths else float("nan"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="the reaches' noise seed")
    parser.add_argument("--reaches", type=int, default=150)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--personalizers", default=",".join(PERSONALIZERS))
    args = parser.parse_args()
    print("case             personalizer      given  covers  covers(all)  width  width p90   s")
    for case in args.cases.split(","):
        for name in args.personalizers.split(","):
            start = time.perf_counter()
            row = coverage(case, name, args.sessions, args.seed, args.reaches)
            print(
                f"{case:16s} {name:16s} {row['given']:6.0%} {row['covers']:7.0%} "
                f"{row['covers_all']:12.0%} {row['width']:6.3f} {row['width_90']:10.3f} "
                f"{time.perf_counter() - start:4.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
