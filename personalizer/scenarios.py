"""The scenario suite: seeded populations of simulated patients that break the grey-box model.

Each scenario starts from the grey-box population (`patients.population`, θ* ~ U(1.1, 2.1),
the module's distributions) and changes one thing, drawn per session from a generator seeded
by the population seed and the scenario, so a scenario is reproducible from its seeds alone.
Tune on `TUNING` (population seed 1), report `HELD_OUT` (seed 2)::

    scenario = SCENARIOS["jump"]
    patient = scenario.patient(HELD_OUT)              # 100 people × 10 sessions, noise seed 0
    traj = run_batch(patient, algorithm, settings, scenario.iterations)
    traj.theta_star[-1]                               # θ* at the last reach, per session

With d = θ − θ*_r (θ*_r the optimum at reach r = 0…N−1), p the person's peak u(θ*) and
λ0 < 0 their curvature, the map u(θ) at reach r is:

==============  ============================================================================
scenario        what changes (per session unless said)
==============  ============================================================================
stationary      nothing: the grey-box population itself, u = p + λ0 d²
skewed          u = p + λ0 d² (1 + s d), s = ±U(0.2, 0.4): one side falls faster; still
                monotone on each side over the safe range (its other stationary point is
                2/(3|s|) ≥ 1.67 from θ*)
asymmetric      u = p + λ0 d²·2r/(1 + r) for d > 0, p + λ0 d²·2/(1 + r) for d < 0,
                r = U(3, 5) or its inverse (half each): a kink in curvature at θ*
flat-topped     u = p + 2.5 λ0 |d|³: the quadratic's drop 0.4 away, flatter inside that
drift           θ*_r = θ*_0 ± 0.3·r/(N − 1), towards the middle of the range
jump            θ*_r = θ*_0 ± 0.3 from reach N/2 on (r ≥ N//2), towards the middle
heavy-tails     v ~ t₃/√3 (unit variance, heavy tails) instead of N(0, 1)
outliers        5 % of reaches fail: the score drops by U(0.5, 1)·p
slow-10         first-order adaptation of time constant τ ~ U(8, 12) reaches:
                Φ = [[0, 1], [0, e^(−1/τ)]], Γ0 ~ U(0, 0.1), unity gain
slow-30         the same with τ ~ U(25, 35)
bound-low       θ* ~ U(0.85, 0.95) (the curvature and peak are the person's)
bound-high      θ* ~ U(2.25, 2.35)
scale-0.1       scores 0.1·J (noise included): the same sessions in other units
scale-10        scores 10·J
offset          scores J + 500
short           40 reaches instead of 150
noise-growing   σ_r = σ·(1 + 2 r/(N − 1)): three times the noise at the end
==============  ============================================================================

The scaled, offset, short and noise-growing scenarios use the stationary people and noise
draws unchanged, so their rows differ from the stationary one only by what they change.

**The realistic family** (`FAMILIES["realistic"]`) is built from real patients instead of the
grey-box model (`personalizer.realistic`: asymmetric bathtub maps, noise that grows with the
cost and is right-skewed and shared by neighbouring reaches, learning during the session,
θ* ~ U(1.3, 2.5)), run in the session range 0.8–2.6 that holds every θ*:

================  ==========================================================================
scenario          what it is
================  ==========================================================================
realistic         relative degree 0, 150 reaches from θ_0 = 1.0
realistic-60      the same sessions, 60 reaches
realistic-lag     relative degree 1: the score shows the previous reach's θ
realistic-warm    a warm start: the accepted θ is θ* ∓ U(0.3, 0.6) (cut to 0.8–2.4), the
                  session starts there with it as its prior (sd 0.05)
================  ==========================================================================
"""

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from personalizer import realistic, task
from personalizer.patients import GreyBoxPatient, Subject, population

TUNING = 1
"""Population seed of the tuning populations."""
HELD_OUT = 2
"""Population seed of the held-out populations: report these, never tune on them."""
ITERATIONS = 150
WARM_PRIOR_SD = 0.05
"""θ units: sd of the accepted θ of the realistic warm start (a converged verdict's)."""


@dataclasses.dataclass(frozen=True)
class Twist:
    """What a scenario changes, per session (arrays of one entry per session)."""

    shape: str = "quadratic"
    """quadratic, skewed, asymmetric or flat-topped."""
    skew: np.ndarray | float = 0.0
    """s of the skewed map."""
    ratio: np.ndarray | float = 1.0
    """r of the asymmetric map: curvature right of θ* over curvature left of it."""
    theta_star: np.ndarray | None = None
    """θ*_0 instead of the person's own."""
    move: np.ndarray | float = 0.0
    """Total change of θ* over the session (θ units, signed)."""
    move_kind: str = "none"
    """none, drift (linear over the session) or jump (at reach N//2)."""
    heavy_tails: bool = False
    outliers: float = 0.0
    """Share of reaches that fail."""
    noise_growth: float = 1.0
    """σ at the last reach over σ at the first."""
    scale: float = 1.0
    offset: float = 0.0


class ScenarioPatient(GreyBoxPatient):
    """Grey-box people whose map, optimum, noise and score units follow a `Twist`.

    `theta_star` and `preference` are those of the reach about to be made.
    """

    def __init__(
        self,
        subjects: Sequence[Subject],
        twist: Twist,
        iterations: int,
        seed: int | None = None,
        noise_scale: float = 1.0,
    ) -> None:
        super().__init__(subjects, seed, noise_scale)
        self.twist, self.iterations, self.reaches = twist, iterations, 0
        own = -self._lam[:, 1] / (2 * self._lam[:, 0])
        self._peak = self._lam[:, 2] - self._lam[:, 1] ** 2 / (4 * self._lam[:, 0])
        self._start = own if twist.theta_star is None else np.asarray(twist.theta_star, float)
        self._failures = np.random.default_rng([0 if seed is None else seed, 1])

    def _progress(self) -> float:
        return self.reaches / max(self.iterations - 1, 1)

    @property
    def theta_star(self) -> np.ndarray:
        kind = self.twist.move_kind
        if kind == "drift":
            return self._start + self.twist.move * self._progress()
        if kind == "jump" and self.reaches >= self.iterations // 2:
            return self._start + self.twist.move
        return self._start

    def preference(self, theta: np.ndarray) -> np.ndarray:
        d = theta - self.theta_star
        lam0, twist = self._lam[:, 0], self.twist
        if twist.shape == "skewed":
            drop = lam0 * d * d * (1 + twist.skew * d)
        elif twist.shape == "asymmetric":
            ratio = np.asarray(twist.ratio)
            drop = lam0 * d * d * np.where(d > 0, 2 * ratio, 2) / (1 + ratio)
        elif twist.shape == "flat-topped":
            drop = 2.5 * lam0 * np.abs(d) ** 3
        else:
            drop = lam0 * d * d
        return twist.scale * (self._peak + drop) + twist.offset

    def _noise(self) -> np.ndarray:
        n = len(self.subjects)
        v = (
            self._rng.standard_t(3, n) / math.sqrt(3)
            if self.twist.heavy_tails
            else self._rng.standard_normal(n)
        )
        growth = 1 + (self.twist.noise_growth - 1) * self._progress()
        return self.twist.scale * growth * self._sigma * v

    def reach(self, theta: np.ndarray | float) -> np.ndarray:
        score = super().reach(theta)
        if self.twist.outliers:
            n = len(self.subjects)
            failed = self._failures.random(n) < self.twist.outliers
            score = score - failed * self._failures.uniform(0.5, 1.0, n) * self._peak
        self.reaches += 1
        return score


Build = Callable[[list[Subject], np.random.Generator], tuple[list[Subject], Twist]]


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str
    build: Build
    iterations: int = ITERATIONS
    theta_range = (task.THETA_MIN, task.THETA_MAX)
    """The session range the scenario is run in."""

    def patient(
        self,
        population_seed: int,
        *,
        people: int = 100,
        seeds: int = 10,
        noise_seed: int = 0,
        noise_scale: float = 1.0,
    ) -> ScenarioPatient:
        """`seeds` sessions of each of `people` people; `noise_seed` seeds the reaches."""
        sessions = [p for p in population(people, population_seed) for _ in range(seeds)]
        salt = sum(map(ord, self.name))
        subjects, twist = self.build(sessions, np.random.default_rng([population_seed, salt]))
        return ScenarioPatient(subjects, twist, self.iterations, noise_seed, noise_scale)


def _toward_middle(people: list[Subject], size: float) -> np.ndarray:
    """±size per session, the sign that moves θ* towards the middle of the range."""
    return np.array([size if p.theta_star < 1.6 else -size for p in people])


def _slow(people: list[Subject], rng: np.random.Generator, tau: tuple[float, float]):
    pole = np.exp(-1 / rng.uniform(*tau, len(people)))
    feedthrough = rng.uniform(0, 0.1, len(people))
    return [
        dataclasses.replace(
            person, phi=((0.0, 1.0), (0.0, float(p))), gamma=(float(g), float((1 - p) * (1 - g)))
        )
        for person, p, g in zip(people, pole, feedthrough, strict=True)
    ], Twist()


def _signs(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.where(rng.random(n) < 0.5, -1.0, 1.0)


def _scenarios() -> dict[str, Scenario]:
    def n(people: list[Subject]) -> int:
        return len(people)

    builds: dict[str, Build] = {
        "stationary": lambda p, rng: (p, Twist()),
        "skewed": lambda p, rng: (
            p,
            Twist(shape="skewed", skew=_signs(rng, n(p)) * rng.uniform(0.2, 0.4, n(p))),
        ),
        "asymmetric": lambda p, rng: (
            p,
            Twist(shape="asymmetric", ratio=rng.uniform(3, 5, n(p)) ** _signs(rng, n(p))),
        ),
        "flat-topped": lambda p, rng: (p, Twist(shape="flat-topped")),
        "drift": lambda p, rng: (p, Twist(move=_toward_middle(p, 0.3), move_kind="drift")),
        "jump": lambda p, rng: (p, Twist(move=_toward_middle(p, 0.3), move_kind="jump")),
        "heavy-tails": lambda p, rng: (p, Twist(heavy_tails=True)),
        "outliers": lambda p, rng: (p, Twist(outliers=0.05)),
        "slow-10": lambda p, rng: _slow(p, rng, (8, 12)),
        "slow-30": lambda p, rng: _slow(p, rng, (25, 35)),
        "bound-low": lambda p, rng: (p, Twist(theta_star=rng.uniform(0.85, 0.95, n(p)))),
        "bound-high": lambda p, rng: (p, Twist(theta_star=rng.uniform(2.25, 2.35, n(p)))),
        "scale-0.1": lambda p, rng: (p, Twist(scale=0.1)),
        "scale-10": lambda p, rng: (p, Twist(scale=10.0)),
        "offset": lambda p, rng: (p, Twist(offset=500.0)),
        "short": lambda p, rng: (p, Twist()),
        "noise-growing": lambda p, rng: (p, Twist(noise_growth=3.0)),
    }
    return {
        name: Scenario(name, build, 40 if name == "short" else ITERATIONS)
        for name, build in builds.items()
    }


@dataclasses.dataclass(frozen=True)
class RealisticScenario:
    """A scenario of the realistic family (module doc): `patient` as `Scenario.patient`."""

    name: str
    iterations: int = ITERATIONS
    relative_degree: int = 0
    warm: bool = False
    theta_range = realistic.THETA_RANGE

    def patient(
        self,
        population_seed: int,
        people: int = 100,
        seeds: int = 10,
        noise_seed: int = 0,
        noise_scale: float = 1.0,
    ) -> realistic.RealisticPatient:
        """`seeds` sessions of each of `people` realistic people (the same people in every
        scenario of the family); `noise_seed` seeds the reaches."""
        rng = np.random.default_rng([population_seed, sum(map(ord, "realistic"))])
        sessions = [p for p in realistic.people(people, rng) for _ in range(seeds)]
        accepted = None
        if self.warm:
            star = np.array([p.theta_star for p in sessions])
            move = rng.uniform(*realistic.WARM_MOVE, len(star)) * _signs(rng, len(star))
            accepted = np.clip(star - move, task.THETA_MIN, task.THETA_MAX)
        return realistic.RealisticPatient(
            sessions, noise_seed, noise_scale, self.relative_degree, accepted
        )


def _realistic() -> dict[str, RealisticScenario]:
    family = [
        RealisticScenario("realistic"),
        RealisticScenario("realistic-60", iterations=60),
        RealisticScenario("realistic-lag", relative_degree=1),
        RealisticScenario("realistic-warm", warm=True),
    ]
    return {s.name: s for s in family}


SCENARIOS: dict[str, Scenario | RealisticScenario] = {**_scenarios(), **_realistic()}
"""Every scenario by name, in the order the benchmark prints them (see the module doc)."""
FAMILIES = {"realistic": [name for name in SCENARIOS if name.startswith("realistic")]}
"""Names that stand for several scenarios (`synergyfit benchmark --scenarios realistic`)."""
