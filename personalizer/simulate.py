"""Closed-loop sessions: a personalizer and a simulated patient, reach after reach.

`run` drives one patient through the public class API (what a researcher's loop does);
`run_batch` drives a whole population through the pure step function, vectorised over
subjects. Both give the same numbers for the same subject and noise (a test checks it).
"""

import dataclasses

import numpy as np

from personalizer import base
from personalizer.kinematic import KinematicPatient, Reach
from personalizer.patients import GreyBoxPatient


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Row k is reach k + 1: θ applied, its score, then the update that followed it.

    Arrays are (iterations,) for one patient, (iterations, n) for a population.
    """

    theta: np.ndarray
    score: np.ndarray
    theta_hat: np.ndarray
    """θ̂ after the update of that row (the estimate for the next reach)."""
    filtered_score: np.ndarray
    gradient: np.ndarray
    curvature: np.ndarray
    mode: np.ndarray
    """Index into `personalizer.base.MODES`."""


_FIELDS = [f.name for f in dataclasses.fields(Trajectory)]


MAX_REPEATS = 50
"""Discarded reaches in a row after which a simulated session gives up (the θ is unusable)."""


def scored_reach(patient: GreyBoxPatient | KinematicPatient, theta: float) -> float:
    """The score of one completed reach at `theta`; discarded reaches are repeated (paper V-A)."""
    for _ in range(MAX_REPEATS):
        result = patient.reach(theta)
        if not isinstance(result, Reach):
            return result
        if not result.discarded:
            return result.score
    raise RuntimeError(f"{MAX_REPEATS} reaches in a row at θ = {theta} were discarded")


def run(
    patient: GreyBoxPatient | KinematicPatient,
    personalizer: base.Personalizer,
    iterations: int = 150,
) -> Trajectory:
    """`iterations` scored reaches of one patient with `personalizer`, through its `update`."""
    rows = []
    for _ in range(iterations):
        theta = personalizer.theta
        score = scored_reach(patient, theta)
        personalizer.update(score)
        last = personalizer.last
        curvature = np.nan if last.curvature is None else last.curvature
        rows.append(
            (
                theta,
                score,
                last.theta_hat,
                last.filtered_score,
                last.gradient,
                curvature,
                base.MODES.index(last.mode),
            )
        )
    columns = zip(*rows, strict=True) if rows else [[] for _ in _FIELDS]
    return Trajectory(*(np.array(c) for c in columns))


def run_batch(
    patient: GreyBoxPatient,
    algorithm: type[base.Personalizer],
    settings: base.Settings,
    iterations: int = 150,
) -> Trajectory:
    """`iterations` reaches of every subject in `patient`, one vectorised step per reach."""
    n = len(patient.subjects)
    state = algorithm.initial_state(settings, n)
    theta = algorithm.next_theta(settings, state)
    columns: dict[str, list[np.ndarray]] = {name: [] for name in _FIELDS}
    for _ in range(iterations):
        score = patient.reach(theta)
        columns["theta"].append(theta)
        columns["score"].append(score)
        state, out = algorithm.step(settings, state, score)
        for name in _FIELDS[2:]:
            columns[name].append(getattr(out, name))
        theta = out.theta
    return Trajectory(**{k: np.array(v).reshape(iterations, n) for k, v in columns.items()})
