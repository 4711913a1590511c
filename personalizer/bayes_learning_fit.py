"""`bayes_evidence` whose learner side is `learning_fit`'s: one map scaled by a fitted learning.

`bayes_evidence` weighs a filter for a patient who does not learn (still) against one for a
patient who does (learner); the evidence sees the learning only once it is over (reach
30–40), so until then the still filter drives the policy, reading the falling cost as a
slope, and `bayes_evidence_local`'s refit (a local quadratic with free, additive learning
terms) comes too late for a 60-reach session or a warm start. Read as additive terms, the
reaches made while the patient learns say nothing of θ*; read as one map scaled by a
learning factor L_i = 1 + λ e^(−(i−1)/τ) whose λ and τ the scores estimate (λ = 0: a
patient who does not learn), they say as much as the learnt ones (`learning_fit`, its
module doc). On the old default's own reaches of the tuning population (`realistic`, 100
people × 3 sessions, population seed 1), refitted at reach 60 around its θ̂: 73–79 % within
±0.1 with the learning fitted (h = 0.2–0.3), 55 % with the additive terms (h = 0.15).

This personalizer runs `bayes_evidence` unchanged and, every ``refit_every`` (6) reaches from
reach ``refine_from`` (10), refits `learning_fit` around the last estimate shown (cut to the
θ tried) on every reach kept: in every session up to reach ``fit_evidence_until`` (60), then
where the filters give the learner a share of at least ``refit_share`` (0.5; elsewhere the
learner side weighs little, and its filter's estimate stands for it). Where the fit finds
a sure maximum its θ̂ and sd (the sandwich's times ``fit_sd_scale``, 3: the bathtub's bias
is not in the sandwich) stand for the learner filter's in the mixture, and the learner's
share is

    p = max(p_filters, 1 / (1 + exp(−(Λ − b_f))))     up to reach ``fit_evidence_until`` (60)
    p = p_filters                                     after it

with Λ the fit's log likelihood ratio of its best learning candidate to its best stationary
one and b_f = ``fit_prior`` (3 nats). The filters' own θ̂ and sd, their change detectors and
the policy (it follows the mixture) are `bayes_evidence`'s; a patient who does not learn
keeps λ = 0 and p small, so on the stationary suite this is `bayes_evidence` (within 1
point on the tuning populations). The mixture's sd is then widened where the session's own
reaches show the model wrong (a moved or lopsided optimum) and narrowed where their noise
has heavy tails (`misfit`, its module doc, checked on the refit reaches from reach 64):
that sd is the one reported and the one the Thompson targets are drawn with.

**Measured** on the tuning population (population seed 1, 100 people × 3 sessions, 150
reaches; within ±0.1 for `realistic`, `realistic-60`, `-lag`, `-warm`, `stationary`,
`short`, and median settle for `realistic`): 96.7 / 87.0 / 96.3 / 83.3 / 92.7 / 73.7 %,
settle 35, 2-sd coverage 98 / 94 / 86 % (`realistic`, `-lag`, `-warm`);
``bayes-evidence-local`` 92.3 / 56.3 / 91.0 / 75.7 / 92.7 / 73.7 %, settle 69. Without the
fit's evidence (p the filters' alone) the same within 1.5 points but settle 44; with it at
every reach, `slow-10` lost 4 points (75.0 against 79.0 %) and `jump` 2 (its transients read
as learning), hence the limit at reach 60; b_f = 8 or 15 settled at 41. The sd as the
sandwich gave (scale 1) covered 60 % of `realistic`, scale 2 89 %. Refits every 4, 5 or 8
reaches, or the grid λ ∈ {0, 1, 4, 15}: within 3 points. These are without the exploration
floor the registered tuning has (``explore_floor`` 0.055, ``explore_scale`` 1.9, as
``bayes-evidence-local``'s: `bayes_quadratic`, "Moving optima"); with it 96.7 / 88.0 /
96.7 / 88.7 / 92.7 / 75.0 %, settle 35, coverage 97 / 93 / 94 %.

**Cost.** A refit is one batched solve of its 32 weighted least squares (16 candidates (λ,
τ) × relative degree 0 and 1, their sums as weighted moments of x in one matrix product:
0.2–0.4 ms of CPU for one session of 150 reaches on the shared machine); between refits the
last one's θ̂, sd and Λ stand (``local_hat``, ``local_sd``, ``local_found``, ``fit_odds``).
The live path's scalar update (`bayes_evidence_scalar`) calls the same solve. The state
keeps every reach's θ and score, as `bayes_evidence_local`'s does. Refitting only the
sessions the filters give a learner after reach 60 changed no figure above by more than a
reach of settle, and spares a patient who does not learn 15 of its 24 refits.

**What it assumes, and where it breaks.** What `bayes_evidence` assumes of its filters; that
a learner's cost is the learnt map times one factor that decays roughly exponentially
(τ of 4–16 reaches) and its noise grows with it (sd ∝ L^0.75); one smooth optimum within
about ±0.4 of the estimate (the kernel's sd 0.2), a bathtub's asymmetry inside that still
pulling the vertex towards the shallower wall. A patient whose shape of the map changes as
they learn, or whose learning is not one decay (a plateau, then a drop), is read with the
error of that misfit. A patient whose early reaches are worse for another reason (a slow
adaptation, a change of θ* early) can be taken for a learner by the fit's evidence during
the first 60 reaches. A warm start whose θ* has moved gets no help from the fit until its
θ has spread enough to show a curvature (without the exploration floor 83 % within ±0.1 on
tuning, its coverage 86 %; with it 89 %, 94 %).

**A patient who pays for a change of θ.** The kinematic patient (`kinematic`) plans each
reach for the θ it has adapted to, which follows θ at 0.4 of the gap a reach: at its θ* a θ
0.05 away from the adapted one costs it 83 of 139 points, 0.02 costs 20, and after one of
the policy's moves of 0.1–0.2 it is about 5 reaches before the score is the map's again. So
its scores are bimodal (about 35 after a move, 130 once adapted), the filters' κ·m (linear
in a novelty that decays at 0.5 a reach) reads the cost as less than it is and for less
long, and their level sits between the two. A run of adapted reaches then rose above the
prediction, the CUSUM's upward side took it for a moved θ*, and the re-opened belief sent
the session on more moves: 21 of seeds 0–29 within ±0.1 of the measured θ*, 4 of seeds 0–5,
where the same person kept adapted gives 30 of 30. The filters' own κ shows the cost: by
reach 60 it is a median 4.6 of its sds below 0 in the still filter (5–95 % of seeds 0–29:
−6.7 to −2.2; a median −12 at reach 150), without the gate, while in the `realistic` and
`stationary` sessions of the tuning population (30 × 3, read at reaches 10, 20, 40, 60, 100
and 150) it is never below −3.3 (the learner filter's, which the gate reads for that filter,
down to −6.9). With the gate at z_κ = 5 (``change_cost_gate``: only a fall of the scores
counts towards a change where κ is that far below 0), 27 of 30 (6 of seeds 0–5; z_κ = 3, 4
or 6: 26–27, 8: 23); on the tuning population (100 × 3) it changes 2 of the 300
`realistic-warm` sessions and 1 `stationary` one, and none of `realistic`, `-60`, `-lag`,
`short`, `asymmetric`, `jump` or `drift`. What is left: θ̂ there is a median 0.05 above θ*,
and a patient whose cost of change the κ term does not show (one who pays for moves the
policy makes rarely, or less than 5 sds of κ) still has every rise read as a moved θ*. The
CUSUM's upward side held for every patient finds fewer moved warm starts (`realistic-warm`
88.7 → 79.3 % on tuning, 100 × 3): a rise is how an optimum that moved towards where the
session looks shows.

The settings were chosen on the tuning populations only (population seed 1, the realistic
family, `stationary`, `short`, `slow-10` and `jump`); z_κ on the kinematic sessions of seeds
0–29, where it leaves the tuning populations as they were (above).
"""

import dataclasses
from typing import ClassVar

import numpy as np

from personalizer import base, misfit
from personalizer import bayes_evidence as evidence
from personalizer import bayes_evidence_local as evidence_local
from personalizer import bayes_quadratic as bq
from personalizer import learning_fit as fit

_ODDS_LIMIT = 700.0
"""nats: the fit's log likelihood ratio is kept within ±this (NaN: no learning)."""


@dataclasses.dataclass(frozen=True)
class BayesLearningFitSettings(
    evidence.BayesEvidenceSettings, fit.LearningFitSettings, misfit.MisfitSettings
):
    """Tuning of `BayesLearningFitPersonalizer`: `bayes_evidence`'s, the learning fit's, how
    the two are joined, and the misfit check on the reported sd."""

    refine_from: int = 10
    """The first reach that refits."""
    refit_every: int = 6
    """Reaches between two refits."""
    refit_share: float = 0.5
    """p_filters from which a session is refitted after reach ``fit_evidence_until``."""
    fit_sd_scale: float = 3.0
    """Factor on the fit's sandwich sd (the bathtub's bias is not in it)."""
    fit_prior: float = 3.0
    """b_f, nats: the prior log odds against learning in the fit's own evidence."""
    fit_evidence_until: int = 60
    """The last reach at which the fit's own evidence may give the learner side the patient
    (the learning it reads is over by reach 40; after it the filters' evidence decides)."""

    BOUNDS: ClassVar[base.Bounds] = {
        "refine_from": (1, 100_000),
        "refit_every": (1, 1000),
        "refit_share": (0.0, 1.0),
        "fit_sd_scale": (0.0, 100.0),
        "fit_prior": (-1000.0, 1000.0),
        "fit_evidence_until": (0, 100_000),
    }


@dataclasses.dataclass(frozen=True)
class BayesLearningFitState(evidence_local.BayesEvidenceLocalState):
    fit_odds: np.ndarray
    """(n,) the last refit's log likelihood ratio of learning (0 before the first)."""
    misfit_added: np.ndarray
    """(n,) the variance the last misfit check added to the reported sd (`misfit`)."""
    tail_factor: np.ndarray
    """(n,) the factor r it narrowed the filters' sd by (1 before the first check)."""


_KEPT = ("thetas", "scores", "local_hat", "local_sd", "local_found", "fit_odds")
_CHECKED = ("misfit_added", "tail_factor")
_EVIDENCE_FIELDS = [f.name for f in dataclasses.fields(evidence.BayesEvidenceState)]


def _with_fit(state: evidence.BayesEvidenceState, **kept: np.ndarray) -> BayesLearningFitState:
    return BayesLearningFitState(
        **{name: getattr(state, name) for name in _EVIDENCE_FIELDS}, **kept
    )


def initial_state(settings: BayesLearningFitSettings, n: int) -> BayesLearningFitState:
    empty, none = np.zeros((n, 0)), np.zeros(n)
    first = evidence.initial_state(settings, n)
    kept = dict.fromkeys(_KEPT[:2], empty) | dict.fromkeys(_KEPT[2:], none)
    return _with_fit(first, **kept, misfit_added=none, tail_factor=np.ones(n))


def with_prior(
    settings: BayesLearningFitSettings, state: BayesLearningFitState, prior: base.Prior
) -> BayesLearningFitState:
    kept = {name: getattr(state, name) for name in (*_KEPT, *_CHECKED)}
    return _with_fit(evidence.with_prior(settings, state, prior), **kept)


def refit(
    settings: BayesLearningFitSettings,
    centre: np.ndarray,
    thetas: np.ndarray,
    scores: np.ndarray,
    score_ref: np.ndarray,
    unit: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fit's θ̂, its sd (scaled), 1 where it found a sure maximum (θ̂ and sd 0 where
    not) and its log likelihood ratio of learning, from the reaches kept (their scores read
    as y with the session's first score `score_ref` and unit S, `unit`)."""
    centre = np.clip(centre, thetas.min(axis=1), thetas.max(axis=1))
    y = bq._standardised(scores, score_ref[:, None], unit[:, None])
    with np.errstate(all="ignore"):
        hat, sd, odds = fit.learning_estimates(settings, centre, thetas, y)
    found = np.isfinite(hat) & np.isfinite(sd)
    odds = np.clip(np.where(np.isnan(odds), -_ODDS_LIMIT, odds), -_ODDS_LIMIT, _ODDS_LIMIT)
    sd = np.where(found, settings.fit_sd_scale * sd, 0.0)
    return np.where(found, hat, 0.0), sd, found * 1.0, odds


def share(
    settings: BayesLearningFitSettings, iteration: int, filters: np.ndarray, odds: np.ndarray
) -> np.ndarray:
    """p: the filters' evidence for the learner, or the fit's where that says more (from
    the first refit to reach ``fit_evidence_until``)."""
    if iteration < evidence_local.refits_from(settings) or iteration > settings.fit_evidence_until:
        return filters
    return np.maximum(filters, 0.5 * (1 + np.tanh(0.5 * (odds - settings.fit_prior))))


def wanted(settings: BayesLearningFitSettings, iteration: int, filters: np.ndarray) -> np.ndarray:
    """Where reach `iteration` refits: every session while the fit's evidence counts, then
    those the filters' evidence gives a learner's share of at least ``refit_share`` (where
    the learner side weighs nothing, its estimate is not needed)."""
    return (filters >= settings.refit_share) | (iteration <= settings.fit_evidence_until)


def checked(
    settings: BayesLearningFitSettings,
    iteration: int,
    theta_hat: np.ndarray,
    thetas: np.ndarray,
    kept: np.ndarray,
    score_ref: np.ndarray,
    unit: np.ndarray,
    curvature: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The misfit check's added variance and factor (`misfit.measured`) at reach
    `iteration`, from the filters' estimate, the reaches kept (θ and scores, read with the
    session's first score and unit S) and the filters' curvature 2q̂ (score units); None
    where the session has too few reaches for it."""
    start = misfit.first_read(settings, iteration, thetas.shape[1])
    if start is None:
        return None
    y = bq._standardised(kept[:, start:], score_ref[:, None], unit[:, None])
    return misfit.measured(settings, theta_hat, thetas[:, start:], y, 0.5 * curvature / unit)


def step(
    settings: BayesLearningFitSettings, state: BayesLearningFitState, scores: np.ndarray
) -> tuple[BayesLearningFitState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    still, out, learner, learner_out, filters = evidence.learned(settings, state, scores)
    thetas, kept = evidence_local.kept_reaches(state, scores)
    hat, sd, found, odds = state.local_hat, state.local_sd, state.local_found, state.fit_odds
    if evidence_local.refits(settings, state.iteration):
        rows = np.flatnonzero(wanted(settings, state.iteration, filters))
        hat, sd, found, odds = (np.zeros_like(a) for a in (hat, sd, found, odds))
        if rows.size:
            fitted = refit(
                settings,
                state.theta_hat[rows],
                thetas[rows],
                kept[rows],
                still.score_ref[rows],
                still.unit[rows],
            )
            for a, b in zip((hat, sd, found, odds), fitted, strict=True):
                a[rows] = b
    p = share(settings, state.iteration, filters, odds)
    use = found > 0
    learner_side = np.where(use, hat, learner.theta_hat), np.where(use, sd, learner.uncertainty)
    learnt = still, out, learner, learner_out, p
    added, factor = state.misfit_added, state.tail_factor
    if evidence_local.refits(settings, state.iteration):
        theta_hat, _ = evidence.mixture(p, (still.theta_hat, still.uncertainty), learner_side)
        curvature = (1 - p) * out.curvature + p * learner_out.curvature
        check = checked(
            settings,
            state.iteration,
            theta_hat,
            thetas,
            kept,
            still.score_ref,
            still.unit,
            curvature,
        )
        added, factor = check or (np.zeros_like(added), np.ones_like(factor))
    new_state, output = evidence.finished(settings, state, learnt, learner_side, (added, factor))
    fields = dict(zip(_KEPT, (thetas, kept, hat, sd, found, odds), strict=True))
    checks = {"misfit_added": added, "tail_factor": factor}
    return _with_fit(new_state, **fields, **checks), output


class BayesLearningFitPersonalizer(bq.BayesQuadraticPersonalizer):
    """`bayes_evidence` with the learning fit on the learner side (the `base.Personalizer`
    API)."""

    kind = "bayes-learning-fit"
    settings_type = BayesLearningFitSettings
    state_type = BayesLearningFitState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    with_prior = staticmethod(with_prior)
