"""Realistic simulated patients: what real synergy sweeps and real on-line sessions show.

Measured on real people reaching with a synergistic elbow (sweeps of θ from 0.8 to 2.8, four
scored reaches per θ; on-line sessions of 80–92 reaches from θ = 1.0), with the cost
J = 0.5·x_T² + 0.5·x_S² (trunk and shoulder compensation, cm², lower is better):

===========================================  ===============================================
property (real people)                       how the patients here reproduce it
===========================================  ===============================================
cost at θ₀ = 1.0 → at θ*: 35 → 7, 88 → 10,   J* ~ U(6, 18) cm²; the learnt cost at θ₀ follows
64 → 16 cm²                                  from the walls: 50–515 cm² (10th–90th centile)
noise sd near θ* / near θ₀: 3.2 / 10.1,      sd = s*·(J/J*)^α, s* = ρ J*, ρ ~ U(0.3, 0.45),
3.8 / 15.3, 7.1 / 25.6 cm²                   α ~ U(0.6, 0.9): it grows with the cost
gain from θ₀ to θ*: 6.7–20.5 noise sd        G ~ LogU(6, 20) noise sds at 0.6 from θ*
cost rise at θ* ± 0.1: 0.21–0.43 noise sd    b ~ U(0.2, 0.45) noise sds (the two sides'
                                             mean), which sets the power p = ln(G/b)/ln 6 of
                                             |d|: 1.45–2.57; flat bottom, steep walls
asymmetry (rise 0.3 below ÷ 0.3 above):      A ~ LogU(1.2, 4), the side below θ* (where θ₀
3.7, 1.5, 1.3                                lies) the steeper
right-skewed residuals (skewness 0.3–2.2)    a standardised gamma of skewness U(0.3, 2.2)
noise shared by neighbouring reaches         a share c ~ U(0.04, 0.57) of the variance is an
(intraclass correlation 0.04–0.57)           AR(1) of coefficient 0.7 (runs of a few reaches)
the cost falls 3–20× over the session,       learning: L_r = 1 + (L₀ − 1)(1 − r/R)² for r < R,
74 → 11 at an unchanged θ                    1 after, L₀ ~ LogU(3, 20), R ~ U(20, 40) reaches
relative degree 0 (8 of 9 sessions)          the score of reach r shows θ_r (variant 1:
                                             θ_{r−1}; the first reach its own θ, practised)
settled at 1.45–1.76, once at 2.44           θ* ~ U(1.3, 2.5)
θ* moved by −0.51 to +0.63 between days      the warm-start variant: ±U(0.3, 0.6) since then
===========================================  ===============================================

The steady-state map of a person, with d = θ − θ* and k the side's weight::

    J_ss(θ) = J* + s*·k·G·(|d| / 0.6)^p,   k = 2A/(1 + A) below θ*, 2/(1 + A) above

and reach r (from 0) at θ scores ``score = −max(L_r J_ss(θ) + sd(L_r J_ss(θ))·v_r, 0)``,
``v_r = √c w_r + √(1 − c) e_r``, w an AR(1) of unit variance, e the skewed innovation. The
score is minus the cost because personalizers maximise it. `preference(θ)` is the noise-free
−L_r J_ss(θ) of the reach about to be made (what the benchmark's regret uses).

The rise at ±0.1 is drawn from the measured range rather than from the power: a power drawn
on its own (2–3) gave the bottom 0.06–0.26 noise sds (10th–90th centile), flatter than any
real person's, so a ±0.1 band no person shows was asked of the personalizers. For θ* in the
real sessions' 1.45–1.76 the gain from θ₀ is 8–28 noise sds (10th–90th centile).

The family is run in a session range of 0.8–2.6 (`THETA_RANGE`), which holds every θ*: a
clinician widens the default 0.8–2.4 for a patient whose best θ is high.

Where these patients are not the real ones: their costs at θ₀ run higher (θ* goes up to 2.5,
and the walls rise as |d|^p however far θ₀ is: the measured rises pin the shape only out to
θ₀); the learning scales the whole map by one factor, where a real person may also change
its shape; the shared noise is one AR(1) for every person, set from the sweeps' intraclass
correlation rather than from the on-line sessions' autocorrelation.
"""

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

THETA_RANGE = (0.8, 2.6)
"""The session range the realistic family is run in (inside the hard limits 0.5–3.0)."""
THETA_STAR = (1.3, 2.5)
SHARED_NOISE_ARC = 0.7
"""AR(1) coefficient of the shared part of the noise: runs of about three reaches."""
WARM_MOVE = (0.3, 0.6)
"""θ units: how far θ* has moved since the accepted session, in the warm-start variant."""


@dataclasses.dataclass(frozen=True)
class Person:
    """One realistic patient (the module doc's symbols; costs in cm²)."""

    theta_star: float
    best_cost: float
    """J*, cm²."""
    noise_at_best: float
    """s*, cm²: the noise sd at θ*."""
    noise_power: float
    """α: sd ∝ J^α."""
    bottom: float
    """b, noise sds: the cost rise 0.1 from θ*, the mean of the two sides."""
    wall: float
    """G, noise sds: the cost rise 0.6 from θ*, the mean of the two sides."""
    asymmetry: float
    """A: rise 0.3 below θ* over rise 0.3 above."""
    skewness: float
    shared: float
    """c: share of the noise variance shared by neighbouring reaches."""
    learning: float
    """L₀: the cost's factor at the first reach."""
    learning_reaches: float
    """R: reaches after which the factor is 1."""

    @property
    def power(self) -> float:
        """p: the bathtub's power of |θ − θ*|, from its rises at 0.1 and 0.6 (2: a parabola;
        more: a flatter bottom and steeper walls)."""
        return math.log(self.wall / self.bottom) / math.log(6)


def people(n: int, rng: np.random.Generator) -> list[Person]:
    """`n` realistic people drawn from the module doc's distributions."""
    best = rng.uniform(6, 18, n)

    def log_uniform(lo: float, hi: float) -> np.ndarray:
        return np.exp(rng.uniform(math.log(lo), math.log(hi), n))

    columns = dict(
        theta_star=rng.uniform(*THETA_STAR, n),
        best_cost=best,
        noise_at_best=rng.uniform(0.3, 0.45, n) * best,
        noise_power=rng.uniform(0.6, 0.9, n),
        bottom=rng.uniform(0.2, 0.45, n),
        wall=log_uniform(6, 20),
        asymmetry=log_uniform(1.2, 4),
        skewness=rng.uniform(0.3, 2.2, n),
        shared=rng.uniform(0.04, 0.57, n),
        learning=log_uniform(3, 20),
        learning_reaches=rng.uniform(20, 40, n),
    )
    return [Person(**{k: float(v[i]) for k, v in columns.items()}) for i in range(n)]


class RealisticPatient:
    """Many realistic sessions stepped together (one array element each); `reach(theta)`
    returns their scores (−cost). `theta_star` and `preference` are the next reach's."""

    def __init__(
        self,
        subjects: Sequence[Person],
        seed: int = 0,
        noise_scale: float = 1.0,
        relative_degree: int = 0,
        accepted: np.ndarray | None = None,
    ) -> None:
        self.subjects = tuple(subjects)
        self.relative_degree, self.noise_scale, self.reaches = relative_degree, noise_scale, 0
        self.accepted = accepted
        """θ of an earlier accepted session (the warm-start variant), or None."""
        column = {
            name: np.array([getattr(p, name) for p in subjects]) for name in (*_FIELDS, "power")
        }
        self._p = column
        ratio = column["asymmetry"]
        self._below, self._above = 2 * ratio / (1 + ratio), 2 / (1 + ratio)
        self._shape = 4 / column["skewness"] ** 2
        self._rng = np.random.default_rng(seed)
        self._shared = self._rng.standard_normal(len(subjects))
        self._previous: np.ndarray | None = None

    @property
    def theta_star(self) -> np.ndarray:
        return self._p["theta_star"]

    def steady_cost(self, theta: np.ndarray | float) -> np.ndarray:
        """J_ss(θ), cm², once the person has learnt the task."""
        d = np.asarray(theta, dtype=float) - self._p["theta_star"]
        side = np.where(d < 0, self._below, self._above)
        rise = side * self._p["wall"] * (np.abs(d) / 0.6) ** self._p["power"]
        return self._p["best_cost"] + self._p["noise_at_best"] * rise

    def learning_factor(self, reach: int) -> np.ndarray:
        """L_r: how much worse than learnt every cost is at reach `reach` (from 0)."""
        left = np.maximum(1 - reach / self._p["learning_reaches"], 0.0)
        return 1 + (self._p["learning"] - 1) * left * left

    def noise_sd(self, cost: np.ndarray) -> np.ndarray:
        """sd of a reach's cost, cm², at an expected cost `cost`."""
        p = self._p
        return self.noise_scale * p["noise_at_best"] * (cost / p["best_cost"]) ** p["noise_power"]

    def preference(self, theta: np.ndarray | float) -> np.ndarray:
        """−L_r J_ss(θ) for the reach about to be made (noise-free, higher is better)."""
        return -self.learning_factor(self.reaches) * self.steady_cost(theta)

    def reach(self, theta: np.ndarray | float) -> np.ndarray:
        theta = np.broadcast_to(np.asarray(theta, dtype=float), (len(self.subjects),))
        shown = theta if self.relative_degree == 0 or self._previous is None else self._previous
        self._previous = theta
        cost = self.learning_factor(self.reaches) * self.steady_cost(shown)
        n, c, k = len(self.subjects), self._p["shared"], self._shape
        arc = SHARED_NOISE_ARC
        self._shared = arc * self._shared + math.sqrt(1 - arc * arc) * self._rng.standard_normal(n)
        skewed = (self._rng.gamma(k) - k) / np.sqrt(k)
        v = np.sqrt(c) * self._shared + np.sqrt(1 - c) * skewed
        self.reaches += 1
        return -np.maximum(cost + self.noise_sd(cost) * v, 0.0)


_FIELDS = tuple(f.name for f in dataclasses.fields(Person))
