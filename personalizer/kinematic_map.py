"""`synergyfit kinematic`: the kinematic patient's θ → score map, and sessions on it.

The map is the mean score of an adapted person (θ_int = θ) over many reaches at each θ of a
grid over the safe range, discarded reaches counting 0. Its maximum (refined by a parabola
through the best grid point and its neighbours) is the person's θ*. Sessions run every chosen
personalizer on the person with different seeds and are summarised as in `benchmark`, with
the map as the preference u(θ), through the one closed-loop driver (`simulate.drive`).
"""

import argparse
import dataclasses
import sys

import numpy as np
from tqdm import tqdm

from personalizer import registry, task
from personalizer.benchmark import tables
from personalizer.benchmark.metrics import summarise
from personalizer.benchmark.suite import probe_amplitude
from personalizer.kinematic import Arm, KinematicPatient
from personalizer.simulate import Batched, Trajectory, drive, scored_reach

GRID = np.linspace(task.THETA_MIN, task.THETA_MAX, 33)
PEOPLE = {
    "default": Arm(),
    "short arm": Arm(upper_arm_m=0.28, forearm_m=0.33),
    "long arm": Arm(upper_arm_m=0.32, forearm_m=0.40),
}


@dataclasses.dataclass(frozen=True)
class ScoreMap:
    """A person's mean score over `GRID`, with θ* and u(θ) for regret."""

    mean: np.ndarray
    std: np.ndarray
    discarded: np.ndarray

    @classmethod
    def measure(cls, arm: Arm, reaches: int, seed: int = 0) -> "ScoreMap":
        columns = []
        for k, theta in enumerate(GRID):
            person = KinematicPatient(arm, seed=seed * 1000 + k)
            person.theta_internal = float(theta)
            outcomes = [person.reach(float(theta)) for _ in range(reaches)]
            scores = np.array([0.0 if r.discarded else r.score for r in outcomes])
            columns.append((scores.mean(), scores.std(), np.mean([r.discarded for r in outcomes])))
        mean, std, discarded = (np.array(c) for c in zip(*columns, strict=True))
        return cls(mean, std, discarded)

    @property
    def theta_star(self) -> float:
        k = int(np.clip(np.argmax(self.mean), 1, len(GRID) - 2))
        left, mid, right = self.mean[k - 1 : k + 2]
        curvature = left - 2 * mid + right
        offset = 0.0 if curvature >= 0 else 0.5 * (left - right) / curvature
        return float(GRID[k] + np.clip(offset, -1, 1) * (GRID[1] - GRID[0]))

    def preference(self, theta: np.ndarray) -> np.ndarray:
        return np.interp(theta, GRID, self.mean)


class Sessions:
    """`seeds` kinematic patients of one arm as the closed loop's patients (one session each,
    seed k), with the arm's measured map as the preference u(θ) and its θ*."""

    def __init__(self, arm: Arm, score_map: ScoreMap, seeds: int) -> None:
        self.people = [KinematicPatient(arm, seed) for seed in range(seeds)]
        self.score_map = score_map
        self.theta_star = np.full(seeds, score_map.theta_star)

    def reach(self, theta: np.ndarray) -> np.ndarray:
        return np.array(
            [scored_reach(p, float(t)) for p, t in zip(self.people, theta, strict=True)]
        )

    def preference(self, theta: np.ndarray) -> np.ndarray:
        return self.score_map.preference(theta)


def sessions(arm: Arm, score_map: ScoreMap, name: str, seeds: int, iterations: int) -> Trajectory:
    """`seeds` sessions of personalizer `name` on the person, (iterations, seeds)."""
    algorithm, settings = registry.TUNINGS[name]
    return drive(Sessions(arm, score_map, seeds), Batched(algorithm, settings, seeds), iterations)


def plot_maps(path: str, maps: dict[str, ScoreMap]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(9, 7), sharex=True, height_ratios=[3, 1], constrained_layout=True
    )
    for name, score_map in maps.items():
        (line,) = top.plot(
            GRID, score_map.mean, marker="o", ms=3, label=f"{name}: θ* = {score_map.theta_star:.2f}"
        )
        top.fill_between(
            GRID,
            score_map.mean - score_map.std,
            score_map.mean + score_map.std,
            color=line.get_color(),
            alpha=0.12,
        )
        top.axvline(score_map.theta_star, color=line.get_color(), ls="--", lw=1)
        bottom.plot(GRID, 100 * score_map.discarded, color=line.get_color())
    top.set_ylabel("mean score J (band: ±1 SD of one reach)")
    top.set_title("Kinematic patient: θ → score, adapted person")
    top.legend()
    bottom.set_ylabel("discarded %")
    bottom.set_xlabel("synergy θ")
    fig.savefig(path, dpi=120)


def kinematic(args: argparse.Namespace) -> int:
    maps = {name: ScoreMap.measure(arm, args.reaches) for name, arm in PEOPLE.items()}
    print(f"θ → mean score over {len(GRID)} synergies, {args.reaches} reaches each")
    for name, score_map in maps.items():
        best = int(np.argmax(score_map.mean))
        print(
            f"  {name:<10} θ* = {score_map.theta_star:.3f}  peak {score_map.mean[best]:.0f}"
            f"  at 0.8: {score_map.mean[0]:.0f}  at 2.4: {score_map.mean[-1]:.0f}"
        )
    if args.plot:
        plot_maps(args.plot, maps)
        print(f"plot: {args.plot}")
    if args.seeds:
        rows = []
        names = args.personalizers.split(",")
        for name in tqdm(names, desc="sessions", disable=None, file=sys.stderr):
            traj = sessions(PEOPLE["default"], maps["default"], name, args.seeds, args.iterations)
            label = "kinematic (default arm)"
            rows.append(summarise(label, name, traj, probe_amplitude=probe_amplitude(name)))
        print(tables.format_table(rows))
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--reaches", type=int, default=300, help="reaches per grid synergy")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the θ → score maps")
    parser.add_argument("--seeds", type=int, default=20, help="sessions per personalizer")
    parser.add_argument("--iterations", type=int, default=150, help="reaches per session")
    parser.add_argument("--personalizers", default=",".join(registry.TUNINGS))
    parser.set_defaults(handler=kinematic)
