"""Two Bayesian quadratic maps side by side, weighed by their evidence: a patient who learns or not.

`bayes_quadratic` with no learning term (``bayes-quadratic``) settles in about 32 reaches on a
stationary patient and finds 74 % of the optima in a short session, but reads a patient who
learns the task during the session (the cost falling 3–20× over the first 20–40 reaches,
whatever θ) as a slope in θ: 39 % of the realistic family's optima held out. Told that the
first reaches are noisier (``bayes-learning``: learning weight w = 10, noise prior weight
n_0 = 0.5) it finds 80 % of them, but it discounts the first reaches always, so it settles
late (59) on a patient who does not learn. Which of the two a patient is, the session's own
scores say. This personalizer runs both filters on the same reaches (the same θ, the same
score unit S and reference J_1) and weighs them by their predictive evidence::

    L_m = log Σ_k exp(ℓ_{m,k})      m ∈ {still, learner}: the filter's own log evidence,
                                    ℓ_{m,k} its candidate k's Σ_i log t_ν(e_i; s_i)
    p   = 1 / (1 + exp(−(L_learner − L_still − b)))      the learner's posterior probability

the one-step-ahead predictive densities of each reach summed (the Student-t densities of the
prediction errors each filter already keeps for its candidate responses; their constants are
the same in both), so L_learner − L_still is the log Bayes factor of "the first reaches are
noisier" against "they are not", and b (``learner_prior``, nats) the prior log odds against
it. The estimate is the two filters' average by p, and its variance the mixture's::

    θ̂ = (1 − p) θ̂_still + p θ̂_learner
    sd² = (1 − p)(sd²_still + (θ̂_still − θ̂)²) + p (sd²_learner + (θ̂_learner − θ̂)²)

so where the evidence is split the gap between the two is counted as uncertainty, and the
verdict cannot be `converged` on one of them while the other disagrees. The policy
(`bayes_quadratic.move`: Thompson targets, probe and step limit; wide targets only while
p < 0.5) follows this estimate; each
filter keeps its own θ̂ and sd for its change detector. The estimate shown is cut to the θ the
session applied, widened by the probe a (and to the range), the cut added to its sd: a θ the
patient never tried is not an estimate.

**What the evidence sees.** Not the learning itself, at first: while a learner's cost is
falling, the still filter reads the fall as a slope in θ plus a noise as large as the first
reaches' (S is measured on them), and predicts those reaches about as well as the learner
filter, which pays ``log(1 + w (1 − i/R)²₊)`` a reach for the variance it allows: by reach
20 the median log Bayes factor is −12 in `realistic` sessions of the tuning population (30
people × 3 sessions) and −6 in `stationary` ones. What tells them apart is what follows: once
a learner has learnt, the cost and its noise are several times smaller than the still
filter's σ̂, measured on the first reaches, while the learner filter measured its σ̂ on the
learnt scale; for a patient who does not learn it is the learner filter's σ̂ that is too
small. The median log Bayes factor then moves to +2 at reach 40, +20 at 60 and +112 at 150
(`realistic`), and to −15, −17 and −20 (`stationary`). So over the first 20–30 reaches p is
small in nearly every session (the estimate and the policy are the still filter's: a patient
who does not learn is `bayes-quadratic`'s). On the tuning population (population seed 1, 100
people × 3 sessions, 150 reaches) p is above 0.5 at reach 20 in none of the `realistic`
sessions and 7 % of the `stationary` ones, at reach 40 in 84 % and 1.3 %, and at the end in
99.7 % and 1.3 %. Within ±0.1 there: `realistic` 74 %
(``bayes-quadratic`` 39 %, ``bayes-learning`` 83 %), `realistic-60` 48 % (29 %, 42 %),
`stationary` 92.3 % with settle 34 (93.0 %, 34), `short` 73.7 % (72.7 %, 50 %). The prior
log odds b = 0: b = −10 or −15 (the learner favoured early) moved `realistic` by −6 to +8
points and cost `short` 16–22 (30 people × 3 sessions), b = +5 changed nothing.

**What it assumes, and where it breaks.** Everything `bayes_quadratic` assumes of each filter
(a concave quadratic map, the candidate adaptation responses, a θ* that walks slowly or jumps
now and then), and that a patient either learns the task over about the first R = 30
reaches, the noise falling with the cost, or does not. The evidence needs the learning to be
over before it can see it: for the first 30–40 reaches the still filter drives the policy, on
a learner too, reading the falling cost as a slope (which is why it finds fewer `realistic`
optima than ``bayes-learning``, whose policy discounts those reaches from the start: 74 %
against 83 %), and a 60-reach session of a learner ends with the estimate barely handed over
(48 %). A patient whose first reaches are noisier for another reason (a new device, outliers
early) can be taken for a learner: the estimate is then the learner filter's, slower but
still right on a stationary map. Neither filter fits a bathtub's flat bottom and steep,
asymmetric walls: the global quadratic's vertex lies towards the shallower wall (a median
0.05 above θ* on the realistic family). The evidence is summed over the whole session, so a
change of patient late in it (a new day's scale, say) is weighed against everything before.
Each reach costs two filter updates, so the live path's scalar update
(`bayes_evidence_scalar`) costs about twice `bayes-quadratic`'s.

The settings were chosen on the tuning populations only (population seed 1, the realistic
family, `stationary` and `short`); the learner filter's w and n_0 are ``bayes-learning``'s
(w = 5 or 20 did no better).
"""

import dataclasses
import functools
from typing import Any, ClassVar

import numpy as np

from personalizer import base, misfit
from personalizer import bayes_quadratic as bq

_OWN = (
    "theta_hat",
    "uncertainty",
    "history",
    "lagged",
    "novelty",
    "mean",
    "cov",
    "noise_sum",
    "weight_sum",
    "log_evidence",
    "cusum",
    "misfit",
)
"""The fields of a filter's state that are its own; the rest (the reach, θ, the probe centre
and target, the first reaches, S and J_1) the two filters share."""


WIDE_BELOW_SHARE = 0.5
"""p below which a session's targets may be sent wide (``wide_probe``): a patient who learns
is not."""


@dataclasses.dataclass(frozen=True)
class BayesEvidenceSettings(bq.BayesQuadraticSettings):
    """Tuning of `BayesEvidencePersonalizer`: the still filter's (`bayes_quadratic`'s, its
    learning weight 0) and what the learner filter sets otherwise."""

    learner_weight: float = 10.0
    """w of the learner filter: its first reach taken as 1 + w times noisier (sd)."""
    learner_sigma_weight: float = 0.5
    """n_0 of the learner filter: the weight of its noise prior, reaches."""
    learner_prior: float = 0.0
    """b, nats: the prior log odds against the learner filter."""

    BOUNDS: ClassVar[base.Bounds] = {
        "learner_weight": (0.0, 100.0),
        "learner_sigma_weight": (1e-3, 1e4),
        "learner_prior": (-1000.0, 1000.0),
    }


@functools.cache
def learner_settings(settings: BayesEvidenceSettings) -> bq.BayesQuadraticSettings:
    """The learner filter's settings: the still filter's with w and n_0 of the learner."""
    return dataclasses.replace(
        settings,
        learning_weight=settings.learner_weight,
        sigma_weight=settings.learner_sigma_weight,
    )


@dataclasses.dataclass(frozen=True)
class BayesEvidenceState(bq.BayesQuadraticState):
    """The still filter's state, its θ̂ and sd replaced by the shown estimate (its own kept
    in ``still_hat``, ``still_sd``), and the learner filter's own fields (``learner_*``)."""

    still_hat: np.ndarray
    still_sd: np.ndarray
    learner_theta_hat: np.ndarray
    learner_uncertainty: np.ndarray
    learner_history: np.ndarray
    learner_lagged: np.ndarray
    learner_novelty: np.ndarray
    learner_mean: np.ndarray
    learner_cov: np.ndarray
    learner_noise_sum: np.ndarray
    learner_weight_sum: np.ndarray
    learner_log_evidence: np.ndarray
    learner_cusum: np.ndarray
    learner_misfit: np.ndarray
    learner_share: np.ndarray
    """(n,) p: the learner filter's posterior probability after the last reach."""
    tried_low: np.ndarray
    """(n,) the least θ applied so far (θ_0 before the first reach)."""
    tried_high: np.ndarray
    """(n,) the largest."""


_SHARED = [f.name for f in dataclasses.fields(bq.BayesQuadraticState) if f.name not in _OWN]


def _filters(state: BayesEvidenceState) -> tuple[bq.BayesQuadraticState, bq.BayesQuadraticState]:
    """The still and the learner filter's states, each with its own θ̂ and sd."""
    shared = {name: getattr(state, name) for name in _SHARED}
    still = {name: getattr(state, name) for name in _OWN}
    still |= {"theta_hat": state.still_hat, "uncertainty": state.still_sd}
    learner = {name: getattr(state, f"learner_{name}") for name in _OWN}
    return bq.BayesQuadraticState(**shared, **still), bq.BayesQuadraticState(**shared, **learner)


def _joined(
    still: bq.BayesQuadraticState, learner: bq.BayesQuadraticState, **shown: Any
) -> BayesEvidenceState:
    """The state of the two filters (their shared fields are the still one's), with `shown`."""
    fields = {f.name: getattr(still, f.name) for f in dataclasses.fields(still)}
    fields |= {"still_hat": still.theta_hat, "still_sd": still.uncertainty}
    fields |= {f"learner_{name}": getattr(learner, name) for name in _OWN}
    return BayesEvidenceState(**(fields | shown))


def initial_state(settings: BayesEvidenceSettings, n: int) -> BayesEvidenceState:
    still = bq.initial_state(settings, n)
    learner = bq.initial_state(learner_settings(settings), n)
    return _with_shown(settings, still, learner, still.theta.copy(), still.theta.copy())


def with_prior(
    settings: BayesEvidenceSettings, state: BayesEvidenceState, prior: base.Prior
) -> BayesEvidenceState:
    still, learner = _filters(state)
    still = bq.with_prior(settings, still, prior)
    learner = bq.with_prior(learner_settings(settings), learner, prior)
    return _with_shown(settings, still, learner, state.tried_low, state.tried_high)


def learner_share(
    settings: BayesEvidenceSettings, still_evidence: np.ndarray, learner_evidence: np.ndarray
) -> np.ndarray:
    """p from the candidates' log evidences ℓ, (n, K) each."""
    odds = np.logaddexp.reduce(learner_evidence, axis=-1)
    odds = odds - np.logaddexp.reduce(still_evidence, axis=-1) - settings.learner_prior
    return 0.5 * (1 + np.tanh(0.5 * odds))


def mixture(
    share: np.ndarray, still: tuple[np.ndarray, np.ndarray], learner: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """θ̂ and its sd, the two filters' (θ̂, sd) weighed by the learner's share p."""
    # the still estimate moved by p of the gap: exactly it where the two agree (on a bound, say)
    theta_hat = still[0] + share * (learner[0] - still[0])
    variance = (1 - share) * (still[1] ** 2 + (still[0] - theta_hat) ** 2)
    variance = variance + share * (learner[1] ** 2 + (learner[0] - theta_hat) ** 2)
    return theta_hat, np.minimum(np.sqrt(variance), 1.6)


def tried(
    settings: BayesEvidenceSettings, theta_hat: np.ndarray, sd: np.ndarray, low, high
) -> tuple[np.ndarray, np.ndarray]:
    """The estimate cut to the θ tried, widened by the probe (and to the range), the cut
    counted in its sd."""
    a = settings.dither_amplitude
    lo, hi = np.maximum(low - a, settings.theta_min), np.minimum(high + a, settings.theta_max)
    shown = np.minimum(np.maximum(theta_hat, lo), hi)
    cut = theta_hat - shown
    return shown, np.minimum(np.sqrt(sd * sd + cut * cut), 1.6)


def _with_shown(settings, still, learner, low, high) -> BayesEvidenceState:
    share = learner_share(settings, still.log_evidence, learner.log_evidence)
    theta_hat, sd = mixture(
        share, (still.theta_hat, still.uncertainty), (learner.theta_hat, learner.uncertainty)
    )
    shown, shown_sd = tried(settings, theta_hat, sd, low, high)
    return _joined(
        still,
        learner,
        theta_hat=shown,
        uncertainty=shown_sd,
        learner_share=share,
        tried_low=low,
        tried_high=high,
    )


def learned(settings: BayesEvidenceSettings, state: BayesEvidenceState, scores: np.ndarray):
    """The model part of `step`: the two filters told the reach (each with its step's
    output) and the learner's share p."""
    base.check_scores(scores)
    still, learner = _filters(state)
    still, out = bq.step(settings, still, scores)
    learner, learnt = bq.step(learner_settings(settings), learner, scores)
    share = learner_share(settings, still.log_evidence, learner.log_evidence)
    return still, out, learner, learnt, share


def finished(
    settings: BayesEvidenceSettings,
    state: BayesEvidenceState,
    learnt: tuple,
    learner_estimate: tuple[np.ndarray, np.ndarray],
    check: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[BayesEvidenceState, base.StepOutput]:
    """The rest of `step`, from what `learned` gives and the learner side's (θ̂, sd) (its
    filter's own in `step`): the mixture, the policy, the estimate shown; `check`, the misfit
    check's added variance and factor (`misfit.widened`), changes the mixture's sd first."""
    still, out, learner, learner_out, share = learnt
    theta_hat, sd = mixture(share, (still.theta_hat, still.uncertainty), learner_estimate)
    if check is not None:
        sd = misfit.widened(sd, *check)
    # the policy follows the mixture; what is shown is never a θ the patient did not try
    # a learner is not sent wide: its fitted sd reads the wider reaches as surer than its
    # map's asymmetry allows (`bayes_quadratic`, "Wide probes")
    wide = share < WIDE_BELOW_SHARE
    target, centre, next_theta, mode = bq.move(settings, state, theta_hat, sd, wide)
    low = np.minimum(state.tried_low, state.theta)
    high = np.maximum(state.tried_high, state.theta)
    shown, shown_sd = tried(settings, theta_hat, sd, low, high)
    new_state = _joined(
        still,
        learner,
        theta=next_theta,
        centre=centre,
        target=target,
        theta_hat=shown,
        uncertainty=shown_sd,
        learner_share=share,
        tried_low=low,
        tried_high=high,
    )

    def mixed(name: str) -> np.ndarray:
        return (1 - share) * getattr(out, name) + share * getattr(learner_out, name)

    output = base.StepOutput(
        theta=next_theta,
        theta_hat=shown,
        filtered_score=mixed("filtered_score"),
        gradient=mixed("gradient"),
        curvature=mixed("curvature"),
        mode=mode,
        uncertainty=shown_sd,
    )
    return new_state, output


def step(
    settings: BayesEvidenceSettings, state: BayesEvidenceState, scores: np.ndarray
) -> tuple[BayesEvidenceState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    parts = learned(settings, state, scores)
    learner = parts[2]
    return finished(settings, state, parts, (learner.theta_hat, learner.uncertainty))


class BayesEvidencePersonalizer(bq.BayesQuadraticPersonalizer):
    """The two filters weighed by their evidence (the `base.Personalizer` API)."""

    kind = "bayes-evidence"
    settings_type = BayesEvidenceSettings
    state_type = BayesEvidenceState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    with_prior = staticmethod(with_prior)
