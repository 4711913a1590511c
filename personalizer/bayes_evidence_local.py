"""`bayes_evidence` with `bayes_local`'s refit on the learner side: a learner's θ̂ read near θ̂.

`bayes_evidence` weighs a filter for a patient who does not learn (still) against one for a
patient who does (learner) by their evidence; once a patient has shown to be a learner (p
high) the estimate is the learner filter's, whose global quadratic still reads a bathtub's
asymmetric walls and the walk up them, made while the patient was learning, into its vertex.
This personalizer runs `bayes_evidence` unchanged and, where

    p ≥ ``local_share`` (0.5),   reach ≥ ``refine_from`` (10),

replaces the learner side's (θ̂, sd) in the mixture by `bayes_local.refined`: the best of
the four kernel-weighted local quadratics around the last estimate shown (lag 0 or 1, with
or without learning terms, by BIC; the same equations as `bayes_local`, its module doc),
fitted to every reach kept, its sd with four times the squared moves at twice the kernel's
width and from the learner filter's own θ̂ counted in. The still side, the evidence, the
filters' own θ̂ and sd (their change detectors read them) are `bayes_evidence`'s: a patient
who does not learn (p small) seldom sees the local fit, so on the stationary suite it is
`bayes_evidence` to within 0.5 points (held out).

Unlike `bayes_local`, the refit does not wait for the learner filter to be sure (its sd
below 0.3): by the time the evidence has handed a learner to that filter (reach 30–40) the
local fit is already the better estimate. On the tuning population (population seed 1,
100 people × 3 sessions, 150 reaches; within ±0.1 for `realistic`, `-60`, `-lag`, `-warm`):
waiting for sd < 0.3, 83 / 48 / 88 / 78 % (30 × 3); < 0.5, 82 / 52 / 85 / 69 %; < 0.8,
86 / 53 / 85 / 70 %; never waiting, 91 / 55 / 87 / 70 % (``bayes-evidence``: 74 / 48 / 83
/ 60 %), its 2-sd coverage 88 / 87 / 83 / 69 %; the moves counted four times (bias and gap
weights 4) 92 / 56 / 91 / 76 %, coverage 95 / 96 / 93 / 82 %. A kernel sd of 0.12 or 0.2,
p ≥ 0.2 or 0.8, or refits from reach 30 moved these by at most 5 points either way, and
`stationary` and `short` by at most 0.7.

**Cost.** The refit is one batched solve over the reaches kept (`bayes_local.local_estimates`:
its 8 fits, both widths, in a few dozen array calls, 0.1–0.2 ms of CPU for one session of
150 reaches), made every ``refit_every`` (4) reaches (every 2, 3, 5 or 6: within 3 points
of it on the tuning population); in between, the last refit's θ̂ and sd stand
(``local_hat``, ``local_sd``; ``local_found`` 0 where it found no sure maximum). The live
path's scalar update (`bayes_evidence_scalar`) calls the same solve for its one session: an
update costs 0.24–0.39 ms of CPU on `realistic` patients (``bayes-evidence`` 0.16–0.25 ms
in the same runs; the refitting reaches 0.7–1.1 ms) and 0.17–0.25 ms on `stationary` ones
(`scripts/measure_update_cpu.py`, on the shared machine at load 7–9).

**What it assumes, and where it breaks.** What `bayes_evidence` and `bayes_local` assume
(one smooth optimum near the estimate, learning that decays roughly exponentially, a lag
of 0 or 1 reach). It does nothing while the evidence still favours the still filter, so the
first 30–40 reaches of a learner, and most of a 60-reach session, are `bayes_evidence`'s; a
patient whose early reaches are noisier for another reason is refitted too (on a
stationary map the local fit's vertex is still the map's). Between refits the estimate is
up to ``refit_every`` − 1 reaches old. The state keeps every reach's θ and score (up to
`bayes_local.MAX_REACHES_KEPT`), about 6 kB more a session of 150 reaches.

The settings were chosen on the tuning populations only (population seed 1, the realistic
family, `stationary` and `short`).
"""

import dataclasses
from typing import ClassVar

import numpy as np

from personalizer import base
from personalizer import bayes_evidence as evidence
from personalizer import bayes_local as local
from personalizer import bayes_quadratic as bq


@dataclasses.dataclass(frozen=True)
class BayesEvidenceLocalSettings(evidence.BayesEvidenceSettings, local.LocalFitSettings):
    """Tuning of `BayesEvidenceLocalPersonalizer`: `bayes_evidence`'s, the local fit's, and
    when the local fit stands for the learner filter."""

    local_share: float = 0.5
    """p at or above which the learner side's estimate may be the local fit's."""
    refit_every: int = 4
    """Reaches between two refits."""
    refine_below: float = 1.6
    """θ units: the learner filter's sd below which the refit may stand for it (1.6, the
    cap of an sd: whether or not the filter is sure)."""
    bias_weight: float = 4.0
    """Share of the squared move at twice the kernel's width counted in the variance."""
    gap_weight: float = 4.0
    """Share of the squared move from the learner filter's estimate counted in the variance."""

    BOUNDS: ClassVar[base.Bounds] = {"local_share": (0.0, 1.0), "refit_every": (1, 1000)}


@dataclasses.dataclass(frozen=True)
class BayesEvidenceLocalState(evidence.BayesEvidenceState):
    thetas: np.ndarray
    """(n, m) θ applied on the reaches kept, the oldest first."""
    scores: np.ndarray
    """(n, m) their scores."""
    local_hat: np.ndarray
    """(n,) the last refit's θ̂ (0 where it found none)."""
    local_sd: np.ndarray
    """(n,) its sd."""
    local_found: np.ndarray
    """(n,) 1 where the last refit found a sure maximum, else 0."""


_EVIDENCE_FIELDS = [f.name for f in dataclasses.fields(evidence.BayesEvidenceState)]


def _with_local(state: evidence.BayesEvidenceState, **kept: np.ndarray) -> BayesEvidenceLocalState:
    return BayesEvidenceLocalState(
        **{name: getattr(state, name) for name in _EVIDENCE_FIELDS}, **kept
    )


def initial_state(settings: BayesEvidenceLocalSettings, n: int) -> BayesEvidenceLocalState:
    empty, none = np.zeros((n, 0)), np.zeros(n)
    return _with_local(
        evidence.initial_state(settings, n),
        thetas=empty,
        scores=empty,
        local_hat=none,
        local_sd=none,
        local_found=none,
    )


def with_prior(
    settings: BayesEvidenceLocalSettings, state: BayesEvidenceLocalState, prior: base.Prior
) -> BayesEvidenceLocalState:
    kept = {name: getattr(state, name) for name in ("thetas", "scores")}
    kept |= {name: getattr(state, name) for name in ("local_hat", "local_sd", "local_found")}
    return _with_local(evidence.with_prior(settings, state, prior), **kept)


def refits_from(settings: BayesEvidenceLocalSettings) -> int:
    """The first reach that refits (its ``refine_from``, once the unit S is known)."""
    return max(settings.refine_from, settings.unit_reaches + 1)


def refits(settings: BayesEvidenceLocalSettings, iteration: int) -> bool:
    """Whether reach `iteration` (the state's, before the step) refits."""
    start = refits_from(settings)
    return iteration >= start and (iteration - start) % settings.refit_every == 0


def kept_reaches(
    state: BayesEvidenceLocalState, scores: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """θ and the scores of the reaches kept, this one's (`scores`, at `state.theta`) added."""
    cap = local.MAX_REACHES_KEPT
    thetas = np.concatenate([state.thetas, state.theta[:, None]], 1)[:, -cap:]
    return thetas, np.concatenate([state.scores, scores[:, None]], 1)[:, -cap:]


def step(
    settings: BayesEvidenceLocalSettings, state: BayesEvidenceLocalState, scores: np.ndarray
) -> tuple[BayesEvidenceLocalState, base.StepOutput]:
    """One reach's update for every subject; `scores` (n,) were measured at `state.theta`."""
    learnt = evidence.learned(settings, state, scores)
    still, _, learner, _, share = learnt
    thetas, kept = kept_reaches(state, scores)
    hat, sd, found = state.local_hat, state.local_sd, state.local_found
    wanted = (share >= settings.local_share) & (learner.uncertainty < settings.refine_below)
    if refits(settings, state.iteration):
        hat, sd, found = np.zeros_like(hat), np.zeros_like(sd), np.zeros_like(found)
        rows = np.flatnonzero(wanted)
        if rows.size:
            them = thetas[rows]
            centre = np.clip(state.theta_hat[rows], them.min(axis=1), them.max(axis=1))
            y = bq._standardised(kept[rows], still.score_ref[rows, None], still.unit[rows, None])
            fit, fit_sd = local.refined(settings, centre, them, y, learner.theta_hat[rows])
            ok = np.isfinite(fit) & np.isfinite(fit_sd)
            hat[rows], sd[rows], found[rows] = np.where(ok, fit, 0.0), np.where(ok, fit_sd, 0.0), ok
    use = wanted & (found > 0)
    learner_side = np.where(use, hat, learner.theta_hat), np.where(use, sd, learner.uncertainty)
    new_state, output = evidence.finished(settings, state, learnt, learner_side)
    return _with_local(
        new_state, thetas=thetas, scores=kept, local_hat=hat, local_sd=sd, local_found=found
    ), output


class BayesEvidenceLocalPersonalizer(bq.BayesQuadraticPersonalizer):
    """`bayes_evidence` with the local refit on the learner side (the `base.Personalizer` API)."""

    kind = "bayes-evidence-local"
    settings_type = BayesEvidenceLocalSettings
    state_type = BayesEvidenceLocalState
    step = staticmethod(step)
    initial_state = staticmethod(initial_state)
    with_prior = staticmethod(with_prior)
