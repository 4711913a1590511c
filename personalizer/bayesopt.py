"""Bayesian optimisation, the reference method of human-in-the-loop optimisation labs.

A Gaussian process over θ ∈ [θ_min, θ_max], asked and told once per reach: after each score the
GP posterior is updated and the next θ is the maximiser of the upper confidence bound::

    y ~ GP(0, k),  k(θ, θ') = s_f² exp(−(θ − θ')² / (2ℓ²)),  J_i − J_1 = y(θ_{i−d}) + N(0, s_n²)
    θ_{i+1} = argmax over the allowed θ of  μ(θ) + β σ(θ)
    θ̂      = argmax μ(θ)

The GP lives on a grid (spacing ``grid_step``) and is updated in Kalman form, one rank-one
update per reach, so every subject's arithmetic is elementwise. Each observation is attributed
to the grid point nearest θ. "Allowed" is the whole grid (``max_step=None``: free BO, jumps
anywhere) or the grid points within ``max_step`` of the current θ (step-limited BO: the same
clinical limit as the others). The patient's adaptation dynamics act on every jump: a score
is attributed to θ_{i−d} (``relative_degree`` d, known as for the grey-box), but it also
carries the θ before, which BO does not model; this is what its jumps cost a person.

Hyperparameters are fixed for everybody (one tuning for all, as for the other personalizers),
chosen on the tuning population (`population(100, seed=1)`, own noise; ℓ ∈ {0.3, 0.4, 0.5} ×
β ∈ {1, 2, 3} tried, free and step-limited): ℓ = 0.5 θ (the maps are smooth over the 1.6-wide
range), s_f = 50 (the scores' spread over θ), s_n = 20 (σ of the
paper's subjects), β = 2. Tuning them per patient by marginal likelihood would be tuning per
patient, and with 150 noisy reaches it is itself unstable.

The JSON `state` keeps the observations, not the G×G covariance: `from_state` replays them
through the same updates, so a resumed session is bit-identical and its stored state small.
"""

import dataclasses
import functools
from typing import Any, Self

import numpy as np

from personalizer import base

_EXPLORE, _EXPLOIT = base.MODES.index("explore"), base.MODES.index("exploit")


@dataclasses.dataclass(frozen=True)
class BayesOptSettings(base.Limits):
    """Tuning of `BayesOptPersonalizer` (see the module doc)."""

    grid_step: float = 0.02
    """θ units: spacing of the grid the GP is represented on."""
    lengthscale: float = 0.5
    """ℓ, θ units: length scale of the squared-exponential kernel."""
    signal_std: float = 50.0
    """s_f, score units: prior standard deviation of the map around the first score."""
    noise_std: float = 20.0
    """s_n, score units: standard deviation of a reach's score around the map."""
    exploration_weight: float = 2.0
    """β: weight of the posterior sd in the upper confidence bound."""
    max_step: float | None = None
    """Largest |θ_{i+1} − θ_i|, θ units; None: free BO, any θ on the grid."""
    relative_degree: int = 1
    """d, reaches: a score is attributed to the θ of d reaches before (grey-box model: 1)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.grid_step <= 0 or self.lengthscale <= 0 or self.signal_std <= 0:
            raise ValueError("grid_step, lengthscale and signal_std must be > 0")
        if self.noise_std <= 0 or self.exploration_weight < 0:
            raise ValueError("noise_std must be > 0 and exploration_weight >= 0")
        if self.max_step is not None and self.max_step < self.grid_step:
            raise ValueError("max_step must be at least one grid step (or None)")
        if self.relative_degree not in (0, 1):
            raise ValueError("relative_degree is 0 or 1")


@dataclasses.dataclass(frozen=True)
class BayesOptState:
    iteration: int
    """Index of the next reach, from 1."""
    theta: np.ndarray
    """(n,) θ for the next reach."""
    theta_hat: np.ndarray
    """(n,) θ̂ = argmax of the posterior mean."""
    previous: np.ndarray
    """(n,) θ of the reach before the next one (what a score is attributed to when d = 1)."""
    score_ref: np.ndarray
    """(n,) J_1 (0 before it)."""
    observed: np.ndarray
    """(n, i − 1) grid index each score so far was attributed to (floats, for JSON)."""
    scores: np.ndarray
    """(n, i − 1) those scores minus J_1."""
    mean: np.ndarray
    """(n, G) posterior mean on the grid."""
    cov: np.ndarray
    """(n, G, G) posterior covariance on the grid."""


@functools.cache
def _grid(settings: BayesOptSettings) -> tuple[np.ndarray, np.ndarray]:
    """The grid and the prior covariance on it."""
    count = round((settings.theta_max - settings.theta_min) / settings.grid_step)
    grid = np.linspace(settings.theta_min, settings.theta_max, count + 1)
    distance = (grid[:, None] - grid[None, :]) / settings.lengthscale
    return grid, settings.signal_std**2 * np.exp(-0.5 * distance * distance)


def initial_state(settings: BayesOptSettings, n: int) -> BayesOptState:
    grid, prior = _grid(settings)
    theta = np.full(n, settings.theta_0)
    return BayesOptState(
        iteration=1,
        theta=theta,
        theta_hat=theta.copy(),
        previous=theta.copy(),
        score_ref=np.zeros(n),
        observed=np.zeros((n, 0)),
        scores=np.zeros((n, 0)),
        mean=np.zeros((n, len(grid))),
        cov=np.broadcast_to(prior, (n, *prior.shape)).copy(),
    )


def _nearest(settings: BayesOptSettings, theta: np.ndarray) -> np.ndarray:
    grid, _ = _grid(settings)
    index = np.rint((theta - settings.theta_min) / settings.grid_step).astype(int)
    return np.clip(index, 0, len(grid) - 1)


def _observe(
    settings: BayesOptSettings, mean: np.ndarray, cov: np.ndarray, index: np.ndarray, y: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The GP posterior after one noisy observation y at grid point `index`, per subject."""
    rows = np.arange(len(index))
    k = cov[rows, :, index]
    innovation = cov[rows, index, index] + settings.noise_std**2
    mean = mean + k * ((y - mean[rows, index]) / innovation)[:, None]
    update = k[:, :, None] * (k / innovation[:, None])[:, None, :]
    return mean, np.subtract(cov, update, out=update)


def _choose(
    settings: BayesOptSettings, mean: np.ndarray, cov: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(next θ, θ̂): the UCB maximiser among the allowed grid points, the mean's maximiser."""
    grid, _ = _grid(settings)
    sd = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    bound = mean + settings.exploration_weight * sd
    if settings.max_step is not None:
        allowed = np.abs(grid[None, :] - theta[:, None]) <= settings.max_step
        bound = np.where(allowed, bound, -np.inf)
    return grid[np.argmax(bound, axis=1)], grid[np.argmax(mean, axis=1)]


def step(
    settings: BayesOptSettings, state: BayesOptState, scores: np.ndarray
) -> tuple[BayesOptState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    base.check_scores(scores)
    i, theta = state.iteration, state.theta
    score_ref = scores.copy() if i == 1 else state.score_ref
    y = scores - score_ref
    index = _nearest(settings, state.previous if settings.relative_degree == 1 else theta)
    mean, cov = _observe(settings, state.mean, state.cov, index, y)
    next_theta, theta_hat = _choose(settings, mean, cov, theta)
    next_theta = np.clip(
        base.limit_step(theta, next_theta, settings.max_step),
        settings.theta_min,
        settings.theta_max,
    )

    grid, _ = _grid(settings)
    at = _nearest(settings, theta)
    up, down = np.minimum(at + 1, len(grid) - 1), np.maximum(at - 1, 0)
    rows = np.arange(len(scores))
    gradient = (mean[rows, up] - mean[rows, down]) / (grid[up] - grid[down])
    new_state = BayesOptState(
        iteration=i + 1,
        theta=next_theta,
        theta_hat=theta_hat,
        previous=theta,
        score_ref=score_ref,
        observed=np.concatenate([state.observed, index[:, None].astype(float)], axis=1),
        scores=np.concatenate([state.scores, y[:, None]], axis=1),
        mean=mean,
        cov=cov,
    )
    output = base.StepOutput(
        theta=next_theta,
        theta_hat=theta_hat,
        filtered_score=score_ref + mean[rows, at],
        gradient=gradient,
        curvature=np.full(len(scores), np.nan),
        mode=np.where(next_theta == theta_hat, _EXPLOIT, _EXPLORE),
    )
    return new_state, output


_REPLAYED = ("mean", "cov")


class BayesOptPersonalizer(base.Personalizer):
    """GP-UCB Bayesian optimisation for one patient, free or step-limited (the baseline)."""

    kind = "bayesopt"
    settings_type = BayesOptSettings
    state_type = BayesOptState

    @staticmethod
    def measured_at(settings: Any, state: Any, theta: np.ndarray) -> Any:
        """The next score is attributed to the θ actually applied (a held one)."""
        return dataclasses.replace(state, theta=theta)

    step = staticmethod(step)
    initial_state = staticmethod(initial_state)

    @staticmethod
    def next_theta(settings: BayesOptSettings, state: BayesOptState) -> np.ndarray:
        return state.theta

    @property
    def changing_state(self) -> dict[str, Any]:
        """The observations, not the posterior they give."""
        full = super().changing_state
        return {k: v for k, v in full.items() if k not in _REPLAYED}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Self:
        """The personalizer exactly as it was: the posterior is rebuilt by the same updates."""
        if state.get("kind") != cls.kind:
            raise ValueError(f"a {state.get('kind')!r} state cannot resume a {cls.kind!r}")
        settings = {k: tuple(v) if isinstance(v, list) else v for k, v in state["settings"].items()}
        p = cls(cls.settings_type(**settings))
        initial = p._state
        mean, cov = initial.mean, initial.cov
        for index, y in zip(state["observed"], state["scores"], strict=True):
            mean, cov = _observe(
                p.settings, mean, cov, np.array([int(index)]), np.array([float(y)])
            )
        values = {
            f.name: state[f.name] for f in dataclasses.fields(BayesOptState) if f.name in state
        }
        p._state = BayesOptState(
            **{
                k: v if isinstance(v, int) else np.array([v], dtype=float)
                for k, v in values.items()
            },
            mean=mean,
            cov=cov,
        )
        return p
