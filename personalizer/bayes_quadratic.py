"""A Bayesian personalizer: the patient's quadratic preference map, learnt from every reach.

The grey-box model (paper III) says more than a dither can measure: the steady-state score is
a concave quadratic in θ, and the score of a reach shows the synergies of the reaches before
it through a stable, unity-gain adaptation. This personalizer fits that model to the session's
whole (θ, score) history, with its uncertainty, and moves θ so as to keep learning where the
estimate is unsure (Thompson sampling), within the clinical limits.

**Model.** With x = θ − θ_m (θ_m the middle of the safe range) and y_i = J_i − J_1::

    y_i = β·φ_i + e_i,   β = (c, g, q, κ),   φ_i = (1, Σ_j h_j x_{i−j}, Σ_j h_j x²_{i−j}, m_i)
    u(θ) = J_1 + c + g x + q x²                  the steady-state map; θ* = θ_m − g / (2q)
    m_i  = ρ m_{i−1} + |θ_i − θ_{i−1}| / Δθ_max  how much θ has just changed ("novelty")

h is the adaptation's impulse response (Σ h = 1: unity gain). It is not known per patient, so
K candidate responses are run side by side and averaged by their evidence (below); each is
``h_d = γ_k`` at the relative degree d and ``h_{d+1+j} = (1 − γ_k)(1 − p_k) p_k^j`` after it: a
share γ seen one reach after a change (γ < 0: the undershoot of subject B) and the rest
approaching at the pole p. κ·m_i is the cost of a change itself (the first reaches at a new θ
are worse, whichever way θ moved); the grey-box model has κ = 0, people need not. The lags
before the first reach are θ_0: a person arrives practised at it (as the simulated ones do).

**Estimator.** Per candidate, a Kalman filter on β (Bayesian linear regression made
recursive) from a Gaussian prior, with:

- *outliers*: a Student-t likelihood with ν degrees of freedom, applied as the weight
  ``w = (ν + 1) / (ν + z²)`` of the reach (z: its standardised prediction error), which divides
  the observation variance: a reach that went wrong counts for little;
- *drift*: before each reach the covariance grows by ``δ² d dᵀ`` with ``d = ∂β/∂θ*``
  ``= (2 q̂ x̂*, −2 q̂, 0, 0)``: θ* performs a random walk of δ per reach, while the curvature and
  everything else are kept (forgetting all of β would forget the curvature too);
- *noise level*: σ² is estimated on line from the standardised prediction errors,
  ``σ̂² = (n_0 σ_0² + Σ w e² σ̂²/s) / (n_0 + Σ w)`` with s the prediction variance;
- *adaptation*: candidate k's log evidence ``ℓ_k = Σ log t_ν(e_i; s_i)`` (the prediction
  errors' Student-t density) gives its posterior weight ``π_k ∝ exp(ℓ_k)``.

θ* = argmax over the safe range of the sampled quadratic, for a fixed quasi-random set of
samples of (g, q) from each candidate's posterior (the argmax is on a bound when a sample is
not concave, so the estimate respects concavity without forcing it on the data). θ̂ is the mean
of that posterior mixture, and `uncertainty` its standard deviation.

**Policy.** Every ``H`` reaches a target is drawn, Thompson-style:
``T = θ̂ + clip(s_T·σ_θ̂·z_m, ±c_T)``, with z_m the m-th term of a golden-ratio
(quasi-random, reproducible) normal sequence (z_0 = 0: the first target is θ̂ itself). The
probe centre walks to it, then a small dither probes around the centre::

    C_{i+1} = clip(C_i + k (T − C_i), C_i ± Δθ_max, θ_i ± Δθ_max, [θ_min + a, θ_max − a])
    θ_{i+1} = clip(C_{i+1} + a sin(ω_o (i+1)), θ_i ± Δθ_max, [θ_min, θ_max])

so, by construction, θ stays in range, |θ_{i+1} − θ_i| ≤ Δθ_max and |θ − C| ≤ a (the probe).
The spread of the targets shrinks with σ_θ̂: the session explores while the estimate is
unsure, and settles when it is not.

=========================  ============  ==================================================
symbol                     unit          setting / meaning
=========================  ============  ==================================================
a                          θ units       ``dither_amplitude``: probe amplitude, ≤ 0.05
ω_o                        rad/iter      ``omega_o``: probe frequency
k                          —             ``optimizer_gain``: share of the way to T per reach
Δθ_max                     θ units       ``max_step``: largest change of θ per reach, ≤ 0.1
d                          reaches       ``relative_degree``: first lag the score shows
γ_k, p_k                   —, —          ``lag_feedthrough``, ``lag_pole``: candidate h
L                          reaches       ``lag_length``: lags kept (h truncated, renormalised)
β_0, std                   score units   ``prior_mean``, ``prior_std`` of (c, g, q)
κ prior std                score         ``novelty_prior_std`` (prior mean 0)
ρ                          —             ``novelty_decay``
σ_0, n_0                   score, —      ``sigma_0``, ``sigma_weight``: prior of σ
ν                          —             ``outlier_dof``
δ                          θ/reach       ``drift``
s_T, c_T, H                —, θ, reaches ``explore_scale``, ``explore_cap``, ``explore_hold``
S                          —             ``samples``: quasi-random posterior samples
=========================  ============  ==================================================

The defaults were chosen on the tuning population (`population(100, seed=1)`, 10 sessions
per person on two noise seeds, each subject's own noise), never on A, B or the held-out
population; the README reports all three. The prior is set from the paper, not from the
population: θ* anywhere in the safe range (the slope prior puts ±2 sd at about ±1.3 θ from
θ_m), curvature −2q around the paper's two identified subjects (q = −158, −96) with a wide
spread, the score level free. s_T, H and c_T set the trade-off between finding θ* and the
regret of looking (README, issue 8); δ trades following a drift against a steady θ̂ when
nothing drifts. The quasi-random sequences (targets and posterior samples) are the same in
every session, so a session is reproducible from its scores alone.
"""

import dataclasses
import functools
import math
from typing import Any

import numpy as np
from scipy.special import ndtri

from personalizer import base

MAX_STEP = 0.1
"""θ units: the largest change of θ between two reaches a patient is asked to accept."""
MAX_PROBE = 0.05
"""θ units: the largest probe amplitude subjects accept (paper, section V)."""

_GOLDEN = (math.sqrt(5) - 1) / 2
_R2 = (0.7548776662466927, 0.5698402909980532)
"""The R2 low-discrepancy sequence's steps (1/ρ, 1/ρ² for the plastic number ρ)."""
_SCORE_LIMIT = 1e100
"""Score differences (and squared standardised errors) are clipped here: no reach scores near
it, and beyond it the arithmetic would overflow. θ stays in range whatever the scores."""
_DRIFT_CURVATURE = 10.0
"""Score/θ²: the least |q| used to point the drift direction (q̂ is a noisy estimate)."""
_EXPLORE, _EXPLOIT, _INIT = (base.MODES.index(m) for m in ("explore", "exploit", "init"))


@dataclasses.dataclass(frozen=True)
class BayesQuadraticSettings(base.Settings):
    """Tuning of `BayesQuadraticPersonalizer`; the symbols are the module doc's."""

    dither_amplitude: float = 0.02
    """a, θ units: amplitude of the probe around the centre C (subjects accept a ≤ 0.05)."""
    optimizer_gain: float = 1.0
    """k: share of the distance from C to the target covered per reach, before the step limit."""
    init_iterations: int = 0
    """Reaches held at θ_0 before the first move (the model needs no initialisation period)."""
    max_step: float = MAX_STEP
    """Δθ_max, θ units: the largest |θ_{i+1} − θ_i|, probe included (at most 0.1)."""
    relative_degree: int = 1
    """d, reaches: the score of reach i shows θ from reach i − d back (grey-box model: 1)."""
    lag_feedthrough: tuple[float, float, float] = (-0.2, 0.4, 0.9)
    """γ_k: share of a change of the map seen at lag d, one entry per candidate response."""
    lag_pole: tuple[float, float, float] = (0.5, 0.4, 0.3)
    """p_k: pole of the rest of candidate k's response (same length as ``lag_feedthrough``)."""
    lag_length: int = 12
    """L, reaches: lags of θ kept; each candidate h is truncated there and renormalised."""
    prior_mean: tuple[float, float, float] = (0.0, 0.0, -150.0)
    """Prior mean of (c, g, q): score at θ_m minus the first score; slope; half the curvature."""
    prior_std: tuple[float, float, float] = (100.0, 200.0, 100.0)
    """Prior standard deviations of (c, g, q), score, score/θ, score/θ²."""
    novelty_prior_std: float = 30.0
    """Prior sd of κ, score per unit of m (a full step Δθ_max just made gives m = 1)."""
    novelty_decay: float = 0.5
    """ρ: how much of the novelty of a change is left one reach later."""
    sigma_0: float = 18.0
    """σ_0, score units: prior guess of the reach-to-reach noise (paper: 16.8, 22.4)."""
    sigma_weight: float = 4.0
    """n_0, reaches: weight of σ_0 against the measured prediction errors."""
    outlier_dof: float = 8.0
    """ν: degrees of freedom of the Student-t likelihood (math.inf: Gaussian, no robustness)."""
    drift: float = 0.005
    """δ, θ units per reach: standard deviation of the random walk assumed for θ*."""
    explore_scale: float = 1.6
    """s_T: Thompson targets are drawn with s_T times the posterior sd of θ*."""
    explore_cap: float = 0.3
    """c_T, θ units: the largest distance of a target from θ̂."""
    explore_hold: int = 10
    """H, reaches: a target is kept this long (adaptation settles; the move costs less)."""
    samples: int = 64
    """S: quasi-random samples of each candidate's posterior used for θ̂ and its sd."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 < self.max_step <= MAX_STEP:
            raise ValueError(f"max_step must be in (0, {MAX_STEP}]")
        if not self.dither_amplitude <= MAX_PROBE:
            raise ValueError(f"dither_amplitude must be at most {MAX_PROBE}")
        if len(self.lag_feedthrough) != len(self.lag_pole) or not self.lag_pole:
            raise ValueError("lag_feedthrough and lag_pole need one entry per candidate")
        if not all(0 <= p < 1 for p in self.lag_pole):
            raise ValueError("lag_pole entries must be in [0, 1)")
        if not 0 <= self.relative_degree < self.lag_length:
            raise ValueError("relative_degree must be in [0, lag_length)")
        if len(self.prior_mean) != 3 or len(self.prior_std) != 3:
            raise ValueError("prior_mean and prior_std have three entries: c, g, q")
        positive = (
            *self.prior_std,
            self.novelty_prior_std,
            self.sigma_0,
            self.sigma_weight,
            self.outlier_dof,
            self.explore_hold,
            self.samples,
        )
        if min(positive) <= 0:
            raise ValueError(
                "prior sds, sigma_0, sigma_weight, outlier_dof, explore_hold and "
                "samples must be > 0"
            )
        if self.drift < 0 or self.explore_scale < 0 or self.explore_cap < 0:
            raise ValueError("drift, explore_scale and explore_cap must be >= 0")
        if not 0 <= self.novelty_decay < 1:
            raise ValueError("novelty_decay must be in [0, 1)")


@dataclasses.dataclass(frozen=True)
class BayesQuadraticState:
    iteration: int
    """Index of the next reach, from 1."""
    theta: np.ndarray
    """(n,) θ for the next reach."""
    theta_hat: np.ndarray
    """(n,) θ̂: posterior mean of θ*."""
    uncertainty: np.ndarray
    """(n,) posterior standard deviation of θ*, θ units."""
    centre: np.ndarray
    """(n,) C: the probe centre."""
    target: np.ndarray
    """(n,) T: where C is heading."""
    history: np.ndarray
    """(n, L) θ of the last L reaches, the latest first."""
    novelty: np.ndarray
    """(n,) m."""
    score_ref: np.ndarray
    """(n,) J_1, the first score (0 before it)."""
    mean: np.ndarray
    """(n, K, 4) posterior mean of β, per candidate response."""
    cov: np.ndarray
    """(n, K, 4, 4) posterior covariance of β."""
    noise_sum: np.ndarray
    """(n, K) Σ w e² σ̂²/s."""
    weight_sum: np.ndarray
    """(n, K) Σ w."""
    log_evidence: np.ndarray
    """(n, K) ℓ_k."""


@functools.cache
def _lag_weights(settings: BayesQuadraticSettings) -> np.ndarray:
    """(K, L) candidate impulse responses h over lags 0…L−1, each summing to one."""
    d, length = settings.relative_degree, settings.lag_length
    rows = []
    for gamma, pole in zip(settings.lag_feedthrough, settings.lag_pole, strict=True):
        h = np.zeros(length)
        h[d] = gamma
        h[d + 1 :] = (1 - gamma) * (1 - pole) * pole ** np.arange(length - d - 1)
        rows.append(h / h.sum())
    return np.array(rows)


@functools.cache
def _normal_samples(samples: int) -> tuple[np.ndarray, np.ndarray]:
    """S quasi-random standard-normal pairs (the R2 sequence through the normal quantile)."""
    m = np.arange(1, samples + 1)
    return tuple(ndtri((0.5 + m * step) % 1.0) for step in _R2)


def _quasi_normal(m: int) -> float:
    """The m-th term of a golden-ratio normal sequence: 0, −1.18, 0.63, −0.37, 1.91, …"""
    return float(ndtri((0.5 + m * _GOLDEN) % 1.0))


def _midpoint(settings: BayesQuadraticSettings) -> float:
    return (settings.theta_min + settings.theta_max) / 2


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m @ v over the last axes, written out so each subject's sums run in a fixed order."""
    out = m[..., :, 0] * v[..., 0, None]
    for j in range(1, v.shape[-1]):
        out = out + m[..., :, j] * v[..., j, None]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = a[..., 0] * b[..., 0]
    for j in range(1, a.shape[-1]):
        out = out + a[..., j] * b[..., j]
    return out


def _estimate(
    settings: BayesQuadraticSettings, mean: np.ndarray, cov: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and sd of θ* = argmax over the safe range, from the candidate mixture."""
    z1, z2 = _normal_samples(settings.samples)
    l11 = np.sqrt(np.maximum(cov[..., 1, 1], 1e-12))
    l21 = cov[..., 1, 2] / l11
    l22 = np.sqrt(np.maximum(cov[..., 2, 2] - l21 * l21, 1e-12))
    g = mean[..., 1, None] + l11[..., None] * z1
    q = mean[..., 2, None] + l21[..., None] * z1 + l22[..., None] * z2
    half_range = (settings.theta_max - settings.theta_min) / 2
    # The argmax over x in [−r, r] (a range symmetric about θ_m): the peak −g/2q clipped when
    # q < 0; when q ≥ 0 the bound on the side of g's sign, which is what g / (+0) = ±inf
    # clipped gives. (fmax/fmin: a 0/0 sample lands on a bound instead of spreading a NaN.)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_star = np.fmin(np.fmax(g / np.fmax(-2 * q, 0.0), -half_range), half_range)
    mean_k = np.mean(x_star, axis=-1)
    var_k = np.maximum(np.mean(x_star * x_star, axis=-1) - mean_k * mean_k, 0.0)
    x_hat = np.sum(weights * mean_k, axis=-1)
    var = np.sum(weights * (var_k + (mean_k - x_hat[..., None]) ** 2), axis=-1)
    return x_hat + _midpoint(settings), np.sqrt(var)


def _prior(settings: BayesQuadraticSettings) -> tuple[np.ndarray, np.ndarray]:
    mean = np.array([*settings.prior_mean, 0.0])
    cov = np.diag(np.array([*settings.prior_std, settings.novelty_prior_std]) ** 2)
    return mean, cov


def initial_state(settings: BayesQuadraticSettings, n: int) -> BayesQuadraticState:
    k = len(settings.lag_pole)
    prior_mean, prior_cov = _prior(settings)
    mean = np.broadcast_to(prior_mean, (n, k, 4)).copy()
    cov = np.broadcast_to(prior_cov, (n, k, 4, 4)).copy()
    weights = np.full((n, k), 1 / k)
    theta_hat, uncertainty = _estimate(settings, mean, cov, weights)
    theta = np.full(n, settings.theta_0)
    a = settings.dither_amplitude
    centre = np.clip(theta, settings.theta_min + a, settings.theta_max - a)
    return BayesQuadraticState(
        iteration=1,
        theta=theta,
        theta_hat=theta_hat,
        uncertainty=uncertainty,
        centre=centre,
        target=centre.copy(),
        history=np.full((n, settings.lag_length), settings.theta_0),
        novelty=np.zeros(n),
        score_ref=np.zeros(n),
        mean=mean,
        cov=cov,
        noise_sum=np.zeros((n, k)),
        weight_sum=np.zeros((n, k)),
        log_evidence=np.zeros((n, k)),
    )


def _features(settings: BayesQuadraticSettings, history: np.ndarray, novelty: np.ndarray):
    """(n, K, 4) regressors φ of every candidate response."""
    h = _lag_weights(settings)
    x = history - _midpoint(settings)
    linear = h[None, :, 0] * x[:, 0, None]
    square = h[None, :, 0] * (x[:, 0, None] * x[:, 0, None])
    for j in range(1, h.shape[1]):
        linear = linear + h[None, :, j] * x[:, j, None]
        square = square + h[None, :, j] * (x[:, j, None] * x[:, j, None])
    ones = np.ones_like(linear)
    return np.stack([ones, linear, square, np.broadcast_to(novelty[:, None], ones.shape)], -1)


def _drift_noise(settings: BayesQuadraticSettings, mean: np.ndarray, cov: np.ndarray):
    """cov + δ² d dᵀ, d = ∂β/∂θ* at the current estimate (θ* moves, the curvature does not)."""
    q = np.minimum(mean[..., 2], -_DRIFT_CURVATURE)
    lo, hi = settings.theta_min - _midpoint(settings), settings.theta_max - _midpoint(settings)
    x_star = np.clip(-mean[..., 1] / (2 * q), lo, hi)
    d = np.zeros(mean.shape)
    d[..., 0] = 2 * q * x_star * settings.drift
    d[..., 1] = -2 * q * settings.drift
    return cov + d[..., :, None] * d[..., None, :]


def step(
    settings: BayesQuadraticSettings, state: BayesQuadraticState, scores: np.ndarray
) -> tuple[BayesQuadraticState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    base.check_scores(scores)
    i, a, max_step = state.iteration, settings.dither_amplitude, settings.max_step
    theta = state.theta
    history = np.concatenate([theta[:, None], state.history[:, :-1]], axis=1)
    novelty = (
        settings.novelty_decay * state.novelty + np.abs(theta - state.history[:, 0]) / max_step
    )
    score_ref = scores.copy() if i == 1 else state.score_ref
    with np.errstate(over="ignore", invalid="ignore"):
        y = np.clip(scores - score_ref, -_SCORE_LIMIT, _SCORE_LIMIT)[:, None]
    phi = _features(settings, history, novelty)

    mean, cov = state.mean, state.cov
    if i > 1 and settings.drift > 0:
        cov = _drift_noise(settings, mean, cov)
    sigma2 = (settings.sigma_weight * settings.sigma_0**2 + state.noise_sum) / (
        settings.sigma_weight + state.weight_sum
    )
    cov_phi = _matvec(cov, phi)
    spread = _dot(phi, cov_phi)
    variance = sigma2 + spread
    error = y - _dot(phi, mean)
    z2 = np.minimum(error * error / variance, _SCORE_LIMIT)
    nu = settings.outlier_dof
    if math.isinf(nu):
        weight, log_density = np.ones_like(z2), -0.5 * np.log(variance) - 0.5 * z2
    else:
        weight = (nu + 1) / (nu + z2)
        log_density = -0.5 * np.log(variance) - 0.5 * (nu + 1) * np.log1p(z2 / nu)
    log_evidence = state.log_evidence + log_density if i > 1 else state.log_evidence

    innovation = sigma2 / weight + spread
    mean = mean + cov_phi * (error / innovation)[..., None]
    cov = cov - cov_phi[..., :, None] * cov_phi[..., None, :] / innovation[..., None, None]
    noise_sum = state.noise_sum + weight * z2 * sigma2
    weight_sum = state.weight_sum + weight

    evidence = np.exp(log_evidence - np.max(log_evidence, axis=-1, keepdims=True))
    weights = evidence / np.sum(evidence, axis=-1, keepdims=True)
    theta_hat, uncertainty = _estimate(settings, mean, cov, weights)
    # absurd scores can overflow a setting without robustness (ν = inf): then hold the estimate
    finite = np.isfinite(theta_hat) & np.isfinite(uncertainty)
    theta_hat = np.where(finite, theta_hat, state.theta_hat)
    uncertainty = np.where(finite, uncertainty, state.uncertainty)

    beta = np.sum(weights[..., None] * mean, axis=1)
    x = theta - _midpoint(settings)
    gradient = beta[:, 1] + 2 * beta[:, 2] * x
    filtered = score_ref + beta[:, 0] + (beta[:, 1] + beta[:, 2] * x) * x

    lo, hi = settings.theta_min + a, settings.theta_max - a
    holding = i <= settings.init_iterations
    target = state.target
    draw = i - settings.init_iterations - 1
    if not holding and draw % settings.explore_hold == 0:
        offset = settings.explore_scale * uncertainty * _quasi_normal(draw // settings.explore_hold)
        cap = settings.explore_cap
        target = np.clip(theta_hat + np.clip(offset, -cap, cap), lo, hi)
    centre = state.centre
    if not holding:
        centre = base.limit_step(
            centre, centre + settings.optimizer_gain * (target - centre), max_step
        )
        centre = np.clip(base.limit_step(theta, centre, max_step), lo, hi)
    probe = 0.0 if holding else a * math.sin(settings.omega_o * (i + 1))
    next_theta = base.limit_step(theta, centre + probe, max_step)
    next_theta = np.clip(next_theta, settings.theta_min, settings.theta_max)
    if holding:
        mode = np.full(len(scores), _INIT)
    else:
        mode = np.where(np.abs(target - theta_hat) > a, _EXPLORE, _EXPLOIT)

    new_state = BayesQuadraticState(
        iteration=i + 1,
        theta=next_theta,
        theta_hat=theta_hat,
        uncertainty=uncertainty,
        centre=centre,
        target=target,
        history=history,
        novelty=novelty,
        score_ref=score_ref,
        mean=mean,
        cov=cov,
        noise_sum=noise_sum,
        weight_sum=weight_sum,
        log_evidence=log_evidence,
    )
    output = base.StepOutput(
        theta=next_theta,
        theta_hat=theta_hat,
        filtered_score=filtered,
        gradient=gradient,
        curvature=2 * beta[:, 2],
        mode=mode,
        uncertainty=uncertainty,
    )
    return new_state, output


class BayesQuadraticPersonalizer(base.Personalizer):
    """The Bayesian quadratic-map personalizer for one patient (SPEC §6, issue 8).

    >>> p = BayesQuadraticPersonalizer()
    >>> p.theta                                    # the first reach is at θ_0
    1.0
    >>> next_theta = p.update(142.0)               # the score of that reach
    >>> p.last.uncertainty                         # posterior sd of θ*, θ units  # doctest: +SKIP
    """

    kind = "bayes-quadratic"
    settings_type = BayesQuadraticSettings
    state_type = BayesQuadraticState

    @staticmethod
    def measured_at(settings: Any, state: Any, theta: np.ndarray) -> Any:
        """The next score is attributed to the θ actually applied (a held one)."""
        return dataclasses.replace(state, theta=theta)

    step = staticmethod(step)
    initial_state = staticmethod(initial_state)

    @staticmethod
    def next_theta(settings: BayesQuadraticSettings, state: BayesQuadraticState) -> np.ndarray:
        return state.theta
