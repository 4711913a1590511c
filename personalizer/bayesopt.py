"""Bayesian optimisation, the reference method of human-in-the-loop optimisation labs.

A Gaussian process over θ ∈ [θ_min, θ_max], asked and told once per reach: after each score the
GP posterior is updated and the next θ is the maximiser of the upper confidence bound::

    y ~ GP(0, k),  k(θ, θ') = s_f² exp(−(θ − θ')² / (2ℓ²)),  J_i − J_1 = y(θ_{i−d}) + N(0, s_n²)
    θ_{i+1} = argmax over the allowed θ of  μ(θ) + β σ(θ)
    θ̂      = argmax μ(θ)

The GP lives on a grid (spacing ``grid_step``); each observation is attributed to the grid
point nearest θ. The posterior is held in *information form* in a basis of the kernel's
leading eigenvectors, K ≈ Φ Φᵀ (Φ = U_r Λ_r^½ over the eigenpairs with λ > 10⁻¹⁰ λ_max:
r = 12 of 81 here, and K − Φ Φᵀ is below 10⁻⁷ score² against s_f² = 2500). A score y
attributed to grid point g adds to the precision P and the information vector b::

    P ← P + φ_g φ_gᵀ / s_n²,   b ← b + y φ_g / s_n²         (P = I, b = 0 before any score)
    μ(θ_g) = φ_gᵀ P⁻¹ b,        σ²(θ_g) = φ_gᵀ P⁻¹ φ_g

P and b are sufficient statistics of everything the session has seen, so the state, and each
row stored of it, has a fixed size (r² + r numbers) however long the session runs, and a
resumed session continues bit-identically from them. The posterior equals, to rounding, a
rank-one update per reach on the full G×G covariance, whose stored state would keep every
observation (its size, and the work of resuming it, growing with the session).

"Allowed" is the whole grid (``max_step=None``: free BO, jumps anywhere) or the grid points
within ``max_step`` of the current θ (step-limited BO: the same clinical limit as the others).
The patient's adaptation dynamics act on every jump: a score is attributed to θ_{i−d}
(``relative_degree`` d, known as for the grey-box), but it also carries the θ before, which
BO does not model; this is what its jumps cost a person.

Hyperparameters are fixed for everybody (one tuning for all, as for the other personalizers),
chosen on the tuning population (`population(100, seed=1)`, own noise; ℓ ∈ {0.3, 0.4, 0.5} ×
β ∈ {1, 2, 3} tried, free and step-limited): ℓ = 0.5 θ (the maps are smooth over the 1.6-wide
range), s_f = 50 (the scores' spread over θ), s_n = 20 (σ of the
paper's subjects), β = 2. Tuning them per patient by marginal likelihood would be tuning per
patient, and with 150 noisy reaches it is itself unstable.

"""

import dataclasses
import functools
from typing import Any, ClassVar

import numpy as np

from personalizer import base

_EXPLORE, _EXPLOIT = base.MODES.index("explore"), base.MODES.index("exploit")


MAX_GRID_POINTS = 161
"""G at most: the posterior precision of the basis weights (up to G² numbers, the basis
having at most G functions; stored with every reach) is the state's bulk; 161 points (a
0.01 step over the whole safe range) keep the state, with the scores of a 1000-reach
session, under 2¹⁵ numbers (256 KiB as float64)."""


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

    BOUNDS: ClassVar[base.Bounds] = {
        "grid_step": (0.005, 1.0),
        "lengthscale": (0.01, 10.0),
        "signal_std": (1e-3, 1e4),
        "noise_std": (1e-3, 1e4),
        "exploration_weight": (0.0, 100.0),
        "max_step": (0.005, 2.5),
        "relative_degree": (0, 1),
    }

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
        if (self.theta_max - self.theta_min) / self.grid_step > MAX_GRID_POINTS - 1:
            raise ValueError(
                f"grid_step is too fine: at most {MAX_GRID_POINTS} grid points"
                f" (grid_step >= {(self.theta_max - self.theta_min) / (MAX_GRID_POINTS - 1):.4g})"
            )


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
    precision: np.ndarray
    """(n, r, r) P, the posterior precision of the basis weights."""
    information: np.ndarray
    """(n, r) b = Σ y φ_g / s_n² over the scores so far."""


EIGEN_TOLERANCE = 1e-10
"""Kernel eigenvalues below this share of the largest are dropped (module doc)."""


@functools.lru_cache(maxsize=16)
def _grid(settings: BayesOptSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid, the prior covariance on it and its basis Φ (G × r), K ≈ Φ Φᵀ."""
    count = round((settings.theta_max - settings.theta_min) / settings.grid_step)
    grid = np.linspace(settings.theta_min, settings.theta_max, count + 1)
    distance = (grid[:, None] - grid[None, :]) / settings.lengthscale
    prior = settings.signal_std**2 * np.exp(-0.5 * distance * distance)
    values, vectors = np.linalg.eigh(prior)
    keep = values > EIGEN_TOLERANCE * values[-1]
    return grid, prior, vectors[:, keep] * np.sqrt(values[keep])


def initial_state(settings: BayesOptSettings, n: int) -> BayesOptState:
    _, _, phi = _grid(settings)
    rank = phi.shape[1]
    theta = np.full(n, settings.theta_0)
    return BayesOptState(
        iteration=1,
        theta=theta,
        theta_hat=theta.copy(),
        previous=theta.copy(),
        score_ref=np.zeros(n),
        precision=np.broadcast_to(np.eye(rank), (n, rank, rank)).copy(),
        information=np.zeros((n, rank)),
    )


def _nearest(settings: BayesOptSettings, theta: np.ndarray) -> np.ndarray:
    grid, _, _ = _grid(settings)
    index = np.rint((theta - settings.theta_min) / settings.grid_step).astype(int)
    return np.clip(index, 0, len(grid) - 1)


def posterior(
    settings: BayesOptSettings, precision: np.ndarray, information: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(mean, sd) of the GP on the grid, per subject: (n, G) each.

    With P = L Lᵀ (Cholesky) and z_g = L⁻¹ φ_g, u = L⁻¹ b: μ_g = z_gᵀ u and σ²_g = |z_g|². The
    triangular solve is written out over subjects, so each subject's numbers are the same
    alone or in a batch (and it is faster than a batched LAPACK solve for r = 12).
    """
    _, _, phi = _grid(settings)
    n, rank = information.shape
    # subjects on the middle axis, so every row below is one contiguous (n, 1 + G) block
    lower = np.ascontiguousarray(np.linalg.cholesky(precision).transpose(1, 2, 0)[..., None])
    rhs = np.concatenate(
        [information.T[:, :, None], np.broadcast_to(phi.T[:, None], (rank, n, len(phi)))], 2
    )
    z = np.empty_like(rhs)
    for i in range(rank):
        row = rhs[i]
        for k in range(i):
            row = row - lower[i, k] * z[k]
        z[i] = row / lower[i, i]
    mean = z[0, :, 1:] * z[0, :, :1]
    variance = z[0, :, 1:] * z[0, :, 1:]
    for i in range(1, rank):
        mean = mean + z[i, :, 1:] * z[i, :, :1]
        variance = variance + z[i, :, 1:] * z[i, :, 1:]
    return mean, np.sqrt(variance)


def _choose(
    settings: BayesOptSettings, mean: np.ndarray, sd: np.ndarray, theta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(next θ, θ̂): the UCB maximiser among the allowed grid points, the mean's maximiser."""
    grid, _, _ = _grid(settings)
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
    rows = np.arange(len(scores))
    _, _, phi = _grid(settings)
    noise_var = settings.noise_std**2
    basis = phi[index]
    precision = state.precision + basis[:, :, None] * basis[:, None, :] / noise_var
    information = state.information + basis * (y / noise_var)[:, None]
    mean, sd = posterior(settings, precision, information)
    next_theta, theta_hat = _choose(settings, mean, sd, theta)
    next_theta = np.clip(
        base.limit_step(theta, next_theta, settings.max_step),
        settings.theta_min,
        settings.theta_max,
    )

    grid, _, _ = _grid(settings)
    at = _nearest(settings, theta)
    up, down = np.minimum(at + 1, len(grid) - 1), np.maximum(at - 1, 0)
    gradient = (mean[rows, up] - mean[rows, down]) / (grid[up] - grid[down])
    new_state = BayesOptState(
        i + 1, next_theta, theta_hat, theta, score_ref, precision, information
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


class BayesOptPersonalizer(base.Personalizer):
    """GP-UCB Bayesian optimisation for one patient, free or step-limited (the baseline).

    It takes no `Prior` beyond starting at its θ (`uses_prior` false): its belief is a GP over
    the whole map, which a belief about θ* alone does not translate into (README).
    """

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

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "BayesOptPersonalizer":
        """Also a state in the older form that listed every observation instead
        (``observed`` grid indices, ``scores`` minus J_1): they are summed into P and b."""
        if "observed" in state:
            settings = cls.settings_type(**state["settings"])
            _, _, phi = _grid(settings)
            basis = phi[np.array(state["observed"], dtype=int)]
            y = np.array(state["scores"], dtype=float)
            noise_var = settings.noise_std**2
            state = {k: v for k, v in state.items() if k not in ("observed", "scores")}
            state["precision"] = (np.eye(phi.shape[1]) + basis.T @ basis / noise_var).tolist()
            state["information"] = (basis.T @ y / noise_var).tolist()
        return super().from_state(state)
