"""The Bayesian quadratic personalizer with a local estimate: the map refitted near θ̂.

`bayes_quadratic` fits one quadratic to the whole session, recursively. On the realistic
family (asymmetric bathtub maps, noise that grows with the cost, a patient who learns the task
during the session) its ``bayes-learning`` tuning ends 13 % of the tuning population's
sessions outside ±0.1 (20 % held out), its final θ̂ a median 0.05 above θ* (on the shallower
wall's side). This personalizer runs
that filter unchanged (its candidate responses, change detection, warm start and learning
weights) and, from reach ``refine_from`` on, while the filter's sd is below ``refine_below``,
replaces its estimate with a local one::

    w_i = K((θ_{i−d} − θ_c)/h) / v_i,   K(u) = exp(−u²/2)          kernel around the centre
    y_i = β·φ_i + e_i,  φ_i = (1, x_i, x_i²)  or  (1, x_i, x_i², e_i, e_i x_i, e_i x_i²)
    x_i = θ_{i−d} − θ_c,  e_i = exp(−(i − 1)/τ),  v_i = 1 or (1 + w e_i)²

fitted by weighted least squares to every reach kept (y as in `bayes_quadratic`: in units of
the session's S, relative to the first score, so scale and offset change nothing). θ_c is the
last estimate, cut to the θ tried, so the kernel walks with the estimate reach after reach.
Four fits are made, relative degree d = 0 or 1, with or without the learning terms (a map
that falls by a decaying amount, its early reaches noisier by v_i); the one with the best
kernel-weighted likelihood less ½ P ln Σ K (BIC: the learning terms must earn their three
coefficients) gives θ̂ = θ_c − g/2q, where its curvature is negative by more than
``sure_local`` sds and the vertex lies within 2h of θ_c; elsewhere the filter's estimate
stands. Whichever stands, θ̂ is cut to the θ tried, widened by the probe (and to the range),
the cut added to its sd: a θ the patient never tried is not an estimate.

Both parts count, measured on the tuning population (`realistic`, 30 people × 3 sessions):
93 % within ±0.1 with both, 86 % with the kernel but no learning terms, 86 % with the learning
terms but no kernel (h = 10), 87 % with h = 0.08 and 92 % with h = 0.3; the filter alone
(``bayes-learning``) 87 %. What the kernel leaves out is the reaches far from θ̂, chiefly the
walk from θ_0 up a steep wall, made while the patient was still learning, whose costs and
noise are the session's largest. (On a noise-free asymmetric map sampled as a session
samples it the local fit's vertex is no closer to θ* than the global one's: the gain is in
what it leaves out.)

**Uncertainty.** The sd is the delta method's on a sandwich covariance of (g, q) built from the
residuals themselves (noise that grows with the cost needs no model of its own), to which two
squared moves are added: the estimate's move when the kernel is twice as wide (a quadratic's
bias grows with the width it is fitted over) and its move from the filter's estimate (where the
two disagree, neither is sure). The policy (`bayes_quadratic.move`) then follows this estimate
and sd.

**What it assumes, and where it breaks.** That the map is smooth and has one optimum near the
estimate (a kernel sd ``bandwidth`` of 0.15 sees about ±0.3, and an asymmetry inside that
still pulls the vertex towards the shallower side); that learning, if any, decays roughly
exponentially over the first few τ reaches; that the lag is 0 or 1 reach (slower adaptation
is left to the filter, which it still runs). It learns nothing before the filter is fairly
sure: while the filter's sd is above ``refine_below`` (for a learning patient, most of the
first 60 reaches) the estimate is the filter's, so a short session gains little. The stored
state keeps every reach's θ and score (up to `MAX_REACHES_KEPT`); each update runs the
filter's batched step for one session and the eight weighted fits over the reaches kept (one
batched solve, `local_estimates`: 0.1–0.2 ms of it), 1.0–1.3 ms of CPU on the shared
machine (`bayes-learning`'s scalar update: 0.1–0.2 ms).

The settings were chosen on the tuning populations only (population seed 1, 30 people × 3
sessions, the realistic family and the stationary scenario).
"""

import dataclasses
import functools
from typing import Any, ClassVar

import numpy as np

from personalizer import base
from personalizer import bayes_quadratic as bq

MAX_REACHES_KEPT = 400
"""Reaches whose θ and score the state keeps (the oldest are dropped beyond)."""
_RIDGE_MATRIX = 1e-6 * np.eye(6)
"""Added to the fits' normal matrices, in units of S²: defined when θ barely moved."""


@dataclasses.dataclass(frozen=True)
class LocalFitSettings:
    """The local fit's settings (mixed into a personalizer's)."""

    bandwidth: float = 0.15
    """h, θ units: the kernel's sd around the centre."""
    local_decay: float = 8.0
    """τ, reaches: the decay of the local fit's learning terms."""
    local_learning_weight: float = 10.0
    """w: a learning patient's first reach is taken as 1 + w times noisier (sd)."""
    refine_from: int = 10
    """The first reach after which the local estimate may replace the filter's."""
    refine_below: float = 0.3
    """θ units: the filter's sd below which it may."""
    sure_local: float = 3.0
    """Sds by which the local curvature must be negative for a local estimate."""
    bias_weight: float = 1.0
    """Share of the squared move at twice the kernel's width counted in the variance."""
    gap_weight: float = 1.0
    """Share of the squared move from the filter's estimate counted in the variance."""
    sandwich_scale: float = 1.0
    """Factor on the sandwich sd before the moves are added."""

    BOUNDS: ClassVar[base.Bounds] = {
        "bandwidth": (0.01, 10.0),
        "local_decay": (0.1, 1000.0),
        "local_learning_weight": (0.0, 100.0),
        "refine_from": (1, 100_000),
        "refine_below": (0.0, 2.5),
        "sure_local": (0.0, 100.0),
        "bias_weight": (0.0, 100.0),
        "gap_weight": (0.0, 100.0),
        "sandwich_scale": (0.0, 100.0),
    }


@dataclasses.dataclass(frozen=True)
class BayesLocalSettings(bq.BayesQuadraticSettings, LocalFitSettings):
    """Tuning of `BayesLocalPersonalizer`: `bayes_quadratic`'s, and the local fit's."""


@dataclasses.dataclass(frozen=True)
class BayesLocalState(bq.BayesQuadraticState):
    model_hat: np.ndarray
    """(n,) the filter's own θ̂."""
    model_sd: np.ndarray
    """(n,) its sd."""
    thetas: np.ndarray
    """(n, m) θ applied on the reaches kept, the oldest first."""
    scores: np.ndarray
    """(n, m) their scores."""


_FILTER_FIELDS = [f.name for f in dataclasses.fields(bq.BayesQuadraticState)]


def _filter_state(state: BayesLocalState) -> bq.BayesQuadraticState:
    """The filter's state: its own estimate where the local one was shown."""
    fields = {name: getattr(state, name) for name in _FILTER_FIELDS}
    fields |= {"theta_hat": state.model_hat, "uncertainty": state.model_sd}
    return bq.BayesQuadraticState(**fields)


def _with_filter(
    model: bq.BayesQuadraticState, thetas: np.ndarray, scores: np.ndarray, **shown: Any
) -> BayesLocalState:
    fields = {name: getattr(model, name) for name in _FILTER_FIELDS} | shown
    return BayesLocalState(
        **fields,
        model_hat=model.theta_hat,
        model_sd=model.uncertainty,
        thetas=thetas,
        scores=scores,
    )


def initial_state(settings: BayesLocalSettings, n: int) -> BayesLocalState:
    return _with_filter(bq.initial_state(settings, n), np.zeros((n, 0)), np.zeros((n, 0)))


def with_prior(
    settings: BayesLocalSettings, state: BayesLocalState, prior: base.Prior
) -> BayesLocalState:
    model = bq.with_prior(settings, _filter_state(state), prior)
    return _with_filter(model, state.thetas, state.scores)


def _by_width(a: np.ndarray, count: int) -> np.ndarray:
    """(…, D, F) → (…, B, 4): each width's four fits, d-major."""
    lead = a.shape[:-2]
    return a.reshape(*lead, 2, count, 2).swapaxes(-3, -2).reshape(*lead, count, 4)


@functools.lru_cache(maxsize=64)
def _fixed(decay_reaches: float, learning_weight: float, bandwidths: tuple[float, ...], m: int):
    """What the fits of `local_estimates` share whatever the reaches: per fit F (each width,
    without then with the learning terms) −1/2h², 1/v_i, its number of coefficients and the
    mask of its regressors and of their products; the decay e_i over the m reaches."""
    h = np.repeat(np.asarray(bandwidths, dtype=float), 2)[:, None]  # (F = B·L, 1)
    decay = np.exp(-np.arange(m) / decay_reaches)
    learns = np.tile([False, True], len(bandwidths))
    precision = np.where(learns[:, None], (1 + learning_weight * decay) ** -2.0, 1.0)  # (F, m)
    p = np.where(learns, 6.0, 3.0)
    mask = np.where(learns[:, None], 1.0, np.array([1.0, 1, 1, 0, 0, 0]))  # (F, 6)
    outer = (mask[:, :, None] * mask[:, None, :]).reshape(-1, 36)
    fixed = (-0.5 / h**2, h[:, 0], decay, precision, p, mask, outer)
    for a in fixed:
        a.flags.writeable = False
    return fixed


def sure_vertex(
    g: np.ndarray, q: np.ndarray, covariance: np.ndarray, sure_sds: float, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of local quadratics g·x + q·x² with (g, q)'s covariance: g/q (the vertex is at −g/2q),
    the vertex's delta-method variance, and whether a fit is sure (concave by `sure_sds` sds,
    its vertex within 4 kernel widths h)."""
    vgg, vgq, vqq = covariance[..., 0, 0], covariance[..., 0, 1], covariance[..., 1, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = g / q
        var = 0.25 * (vgg - 2 * ratio * vgq + ratio * ratio * vqq) / (q * q)
    sure = (q < 0) & (q * q > sure_sds**2 * vqq) & (np.abs(ratio) < 4 * h)
    return ratio, var, sure


def local_estimates(
    settings: LocalFitSettings,
    centre: np.ndarray,
    thetas: np.ndarray,
    y: np.ndarray,
    bandwidths: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """θ̂ and its sd, (n, B), from the best of the four local fits (module doc) at each
    kernel width in `bandwidths`; NaN where none shows a sure maximum near the centre.

    All 4 B fits are one batched solve: each sum over the reaches (the normal matrix, the
    right-hand side, the sandwich's middle) is one matrix product of the fits' weights with
    the reaches' regressor products φ_a φ_b, and a fit without learning terms has those rows
    and columns masked to zero (its normal matrix block-diagonal, the ridge alone in the
    zero block, so it is the three-coefficient fit). numpy's per-call cost is paid once, not
    4 B times: about 0.1–0.2 ms of CPU for one session of 150 reaches."""
    n, m = thetas.shape
    count = len(bandwidths)
    spread_of, h, decay, precision, p, mask, outer = _fixed(
        settings.local_decay, settings.local_learning_weight, bandwidths, m
    )
    phi = np.empty((n, 2, m, 6))  # (n, D, m, 6): lag 0 and 1
    phi[..., 0] = 1.0
    phi[:, 0, :, 1] = thetas
    phi[:, 1, :1, 1] = thetas[:, :1]
    phi[:, 1, 1:, 1] = thetas[:, :-1]
    phi[..., 1] -= centre[:, None, None]
    phi[..., 2] = phi[..., 1] * phi[..., 1]
    phi[..., 3:] = phi[..., :3] * decay[:, None]
    pairs = (phi[..., :, None] * phi[..., None, :]).reshape(n, 2, m, 36)
    kernel = np.exp(phi[:, :, None, :, 2] * spread_of)  # (n, D, F, m)
    w = kernel * precision
    gram = (np.matmul(w, pairs) * outer).reshape(n, 2, -1, 6, 6) + _RIDGE_MATRIX
    inverse = np.linalg.inv(gram)  # (n, D, F, 6, 6)
    rhs = np.matmul(w * y[:, None, None, :], phi) * mask  # (n, D, F, 6)
    beta = np.matmul(inverse, rhs[..., None])[..., 0]
    residual = y[:, None, None, :] - np.matmul(beta, np.swapaxes(phi, -1, -2))  # (n, D, F, m)
    total = np.maximum(np.sum(kernel, axis=-1), 1.0)  # (n, D, F)
    sigma2 = np.sum(w * residual * residual, axis=-1) / np.maximum(total - p, 1.0)
    spread = sigma2[..., None] / precision
    fit = -0.5 * np.sum(kernel * (np.log(spread) + residual * residual / spread), axis=-1)
    fit = fit - 0.5 * p * np.log(total)
    # the sandwich, Σ (w r)² φ φᵀ between the inverses, for (g, q) alone
    middle = (np.matmul((w * residual) ** 2, pairs) * outer).reshape(gram.shape)
    rows = inverse[..., 1:3, :]
    covariance = rows @ middle @ np.swapaxes(rows, -1, -2)
    covariance = covariance * (m / np.maximum(m - p, 1.0))[:, None, None]
    ratio, var, sure = sure_vertex(beta[..., 1], beta[..., 2], covariance, settings.sure_local, h)
    # per width, the best sure fit, the first of equals (d = 0, 1; without, with learning)
    fits = _by_width(np.stack([np.where(sure, fit, -np.inf), ratio, var]), count)
    best = np.argmax(fits[0], axis=-1)[None, ..., None]
    fit, move, var = np.take_along_axis(fits, best, -1)[..., 0]
    found = fit > -np.inf
    theta_hat = np.where(found, centre[:, None] - 0.5 * move, np.nan)
    return theta_hat, np.where(found, np.sqrt(np.maximum(var, 0.0)), np.nan)


def local_estimate(
    settings: LocalFitSettings,
    centre: np.ndarray,
    thetas: np.ndarray,
    y: np.ndarray,
    bandwidth: float,
) -> tuple[np.ndarray, np.ndarray]:
    """`local_estimates` at one kernel width, (n,) each."""
    theta_hat, sd = local_estimates(settings, centre, thetas, y, (bandwidth,))
    return theta_hat[:, 0], sd[:, 0]


def refined(
    settings: LocalFitSettings,
    centre: np.ndarray,
    thetas: np.ndarray,
    y: np.ndarray,
    filter_hat: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The local θ̂ and its sd, the two squared moves counted in it (module doc,
    "Uncertainty"): NaN where no fit shows a sure maximum near the centre."""
    h = settings.bandwidth
    theta_hat, sd = local_estimates(settings, centre, thetas, y, (h, 2 * h))
    local, wide = theta_hat[:, 0], theta_hat[:, 1]
    moves = (
        settings.bias_weight * np.where(np.isfinite(wide), local - wide, 0.0) ** 2
        + settings.gap_weight * (local - filter_hat) ** 2
    )
    return local, np.sqrt((settings.sandwich_scale * sd[:, 0]) ** 2 + moves)


def step(
    settings: BayesLocalSettings, state: BayesLocalState, scores: np.ndarray
) -> tuple[BayesLocalState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    base.check_scores(scores)
    model, out = bq.step(settings, _filter_state(state), scores)
    thetas = np.concatenate([state.thetas, state.theta[:, None]], 1)[:, -MAX_REACHES_KEPT:]
    kept = np.concatenate([state.scores, scores[:, None]], 1)[:, -MAX_REACHES_KEPT:]
    theta_hat, sd = model.theta_hat, model.uncertainty
    lo, hi = thetas.min(axis=1), thetas.max(axis=1)
    a = settings.dither_amplitude
    tried = np.maximum(lo - a, settings.theta_min), np.minimum(hi + a, settings.theta_max)
    if state.iteration >= max(settings.refine_from, settings.unit_reaches + 1):
        centre = np.clip(state.theta_hat, lo, hi)
        y = bq._standardised(kept, model.score_ref[:, None], model.unit[:, None])
        local, local_sd = refined(settings, centre, thetas, y, model.theta_hat)
        use = np.isfinite(local) & (model.uncertainty < settings.refine_below)
        theta_hat = np.where(use, local, theta_hat)
        sd = np.where(use, local_sd, sd)
    # the policy follows the estimate; what is shown is never a θ the patient did not try:
    # cut to the θ tried, the cut counted in the sd
    target, centre, next_theta, mode = bq.move(settings, state, theta_hat, np.minimum(sd, 1.6))
    shown = np.clip(theta_hat, *tried)
    sd = np.minimum(np.sqrt(sd**2 + (theta_hat - shown) ** 2), 1.6)
    theta_hat = shown
    new_state = _with_filter(
        model,
        thetas,
        kept,
        theta=next_theta,
        theta_hat=theta_hat,
        uncertainty=sd,
        centre=centre,
        target=target,
    )
    output = dataclasses.replace(
        out, theta=next_theta, theta_hat=theta_hat, uncertainty=sd, mode=mode
    )
    return new_state, output


class BayesLocalPersonalizer(bq.BayesQuadraticPersonalizer):
    """`bayes_quadratic`'s personalizer with the local estimate (the `base.Personalizer` API)."""

    kind = "bayes-local"
    settings_type = BayesLocalSettings
    state_type = BayesLocalState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    with_prior = staticmethod(with_prior)
