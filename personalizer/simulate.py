"""The closed loop: a personalizer and simulated patients, reach after reach, in one driver.

`drive(patients, loop, iterations)` is the only loop. A *loop* is whatever chooses θ: many
subjects of one algorithm stepped together through its pure step (`Batched`), personalizers
driven through their public class API (`Scalar`, what a researcher's own loop does), or the
oracle (`personalizer.oracle.Oracle`). *Patients* are anything with ``reach(theta) → scores``
over the subjects, and, for the benchmark's figures, ``theta_star`` and ``preference(theta)``
of the reach about to be made (`GreyBoxPatient`, `scenarios.ScenarioPatient`, the kinematic
sessions of `kinematic_map`). Before reach 1 the estimate is the loop's own initial θ̂, the
same for every caller.

`run` (one patient, the class API) and `run_batch` (a population, vectorised) are the two
public shortcuts; both give the same numbers for the same subject and noise (a test checks it).
"""

import dataclasses
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from personalizer import base
from personalizer.kinematic import KinematicPatient, Reach

MAX_REPEATS = 50
"""Discarded reaches in a row after which a simulated session gives up (the θ is unusable)."""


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
    uncertainty: np.ndarray
    """The reported sd of θ̂ after that row's update; NaN where the algorithm has none."""
    theta_star: np.ndarray
    """The patient's θ* at that reach (NaN where the patient does not know it)."""
    regret: np.ndarray
    """u(θ*) − u(θ) at that reach, on the noise-free map (NaN where unknown)."""
    initial_theta_hat: np.ndarray
    """θ̂ before the first update: (n,), or () for one patient. Not a row."""

    def columns(self, keep: np.ndarray) -> "Trajectory":
        """The sessions `keep` selects (a boolean or index array over subjects)."""
        return Trajectory(**{f.name: getattr(self, f.name)[..., keep] for f in _FIELDS})


_FIELDS = dataclasses.fields(Trajectory)
_OUTPUTS = ("theta_hat", "filtered_score", "gradient", "curvature", "mode", "uncertainty")


class Loop(Protocol):
    theta: np.ndarray
    """(n,) θ of the next reach."""
    theta_hat: np.ndarray
    """(n,) the estimate now."""

    def update(self, scores: np.ndarray) -> base.StepOutput: ...


class Batched:
    """`n` subjects of one algorithm, one vectorised step per reach; `priors` (one per
    subject) start each from its own `base.Prior` as `Personalizer(prior=…)` would."""

    def __init__(
        self,
        algorithm: type[base.Personalizer],
        settings: Any,
        n: int,
        priors: Sequence[base.Prior] | None = None,
    ) -> None:
        self.algorithm, self.settings = algorithm, settings
        if priors is None:
            self.state = algorithm.initial_state(settings, n)
        else:
            if len(priors) != n:
                raise ValueError("one prior per subject")
            self.state = _stack([algorithm(settings, prior=p)._state for p in priors])

    @property
    def theta(self) -> np.ndarray:
        return self.algorithm.next_theta(self.settings, self.state)

    @property
    def theta_hat(self) -> np.ndarray:
        return self.state.theta_hat

    def update(self, scores: np.ndarray) -> base.StepOutput:
        self.state, out = self.algorithm.step(self.settings, self.state, scores)
        return out


def _stack(states: list[Any]) -> Any:
    """One batched state from single-subject ones (leading axis: subjects)."""
    first = states[0]
    return type(first)(
        **{
            f.name: getattr(first, f.name)
            if isinstance(getattr(first, f.name), int)
            else np.concatenate([getattr(s, f.name) for s in states])
            for f in dataclasses.fields(first)
        }
    )


class Scalar:
    """Personalizers driven one by one through their public `update` (the class API)."""

    def __init__(self, personalizers: Sequence[base.Personalizer]) -> None:
        self.personalizers = list(personalizers)

    @property
    def theta(self) -> np.ndarray:
        return np.array([p.theta for p in self.personalizers])

    @property
    def theta_hat(self) -> np.ndarray:
        return np.array([p.theta_hat for p in self.personalizers])

    def update(self, scores: np.ndarray) -> base.StepOutput:
        for p, score in zip(self.personalizers, scores, strict=True):
            p.update(float(score))
        lasts = [p.last for p in self.personalizers]

        def column(name: str) -> np.ndarray:
            values = [getattr(last, name) for last in lasts]
            return np.array([np.nan if v is None else v for v in values], dtype=float)

        return base.StepOutput(
            theta=column("theta"),
            theta_hat=column("theta_hat"),
            filtered_score=column("filtered_score"),
            gradient=column("gradient"),
            curvature=column("curvature"),
            mode=np.array([base.MODES.index(last.mode) for last in lasts]),
            uncertainty=column("uncertainty"),
        )


def scored_reach(patient: KinematicPatient, theta: float) -> float:
    """The score of one completed reach at `theta`; discarded reaches are repeated (paper V-A)."""
    for _ in range(MAX_REPEATS):
        result: Reach = patient.reach(theta)
        if not result.discarded:
            return result.score
    raise RuntimeError(f"{MAX_REPEATS} reaches in a row at θ = {theta} were discarded")


def _known(patients: Any, name: str, *args: Any) -> np.ndarray | float:
    """The patients' θ* or map value where they know it, NaN where not."""
    if not hasattr(patients, name):
        return np.nan
    value = getattr(patients, name)
    return value(*args) if args else value


def drive(patients: Any, loop: Loop, iterations: int) -> Trajectory:
    """`iterations` reaches of every subject in `patients`, θ chosen by `loop`."""
    rows: dict[str, list[np.ndarray]] = {f.name: [] for f in _FIELDS[:-1]}
    initial = np.array(loop.theta_hat, dtype=float)
    for _ in range(iterations):
        theta = loop.theta
        theta_star = _known(patients, "theta_star")
        regret = _known(patients, "preference", theta_star) - _known(patients, "preference", theta)
        scores = np.atleast_1d(np.asarray(patients.reach(theta), dtype=float))
        out = loop.update(scores)
        uncertainty = np.nan if out.uncertainty is None else out.uncertainty
        for name, value in (
            ("theta", theta),
            ("score", scores),
            ("theta_star", theta_star),
            ("regret", regret),
            ("uncertainty", uncertainty),
            *((name, getattr(out, name)) for name in _OUTPUTS[:-1]),
        ):
            rows[name].append(np.broadcast_to(np.asarray(value, dtype=float), scores.shape))
    n = len(initial)
    columns = {k: np.array(v, dtype=float).reshape(iterations, n) for k, v in rows.items()}
    columns["mode"] = columns["mode"].astype(int)
    return Trajectory(**columns, initial_theta_hat=initial)


class _OnePatient:
    """A single patient seen as a population of one (discarded kinematic reaches repeated)."""

    def __init__(self, patient: Any) -> None:
        self.patient = patient

    def reach(self, theta: np.ndarray) -> np.ndarray:
        if isinstance(self.patient, KinematicPatient):
            return np.array([scored_reach(self.patient, float(theta[0]))])
        return np.atleast_1d(self.patient.reach(float(theta[0])))

    def __getattr__(self, name: str) -> Any:
        """`theta_star` and `preference`, where the patient has them (as arrays of one)."""
        value = getattr(self.patient, name)
        if name == "theta_star":
            return np.atleast_1d(value)
        return lambda theta: np.atleast_1d(value(theta))


def run(patient: Any, personalizer: base.Personalizer, iterations: int = 150) -> Trajectory:
    """`iterations` scored reaches of one patient with `personalizer`, through its `update`."""
    traj = drive(_OnePatient(patient), Scalar([personalizer]), iterations)
    return Trajectory(**{f.name: getattr(traj, f.name)[..., 0] for f in _FIELDS})


def run_batch(
    patient: Any,
    algorithm: type[base.Personalizer],
    settings: Any,
    iterations: int = 150,
    priors: Sequence[base.Prior] | None = None,
) -> Trajectory:
    """`iterations` reaches of every subject in `patient`, one vectorised step per reach."""
    return drive(patient, Batched(algorithm, settings, len(patient.subjects), priors), iterations)
