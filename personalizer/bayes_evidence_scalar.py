"""`bayes_evidence` for one session, in plain Python floats: the live path's update.

The two filters are `bayes_quadratic_scalar`'s scalar update (its model part, `learn`, and its
policy, `move`), weighed as `bayes_evidence` weighs them, on the same stored state: a session
can move between this and the batched step at any reach, and the figures agree to rounding
(a test holds them to 1e-9 on seeded sessions). Where the scalar arithmetic fails the reach
is taken by the batched step (`bayes_quadratic_scalar.ScalarBayesQuadratic.update`).
"""

import math
import operator
from typing import Any

import numpy as np

from personalizer import base, misfit
from personalizer import bayes_evidence as evidence
from personalizer import bayes_evidence_local as evidence_local
from personalizer import bayes_learning_fit as learning_fit
from personalizer import bayes_local as local
from personalizer import bayes_quadratic as batched
from personalizer import bayes_quadratic_scalar as scalar

_SHARED = evidence._SHARED
_OWN = evidence._OWN
_LEARNER: dict[int, tuple[Any, Any]] = {}
"""id(settings): (the settings, the learner filter's): `evidence.learner_settings` without
hashing the settings' fields every reach."""


def _learner_settings(s: evidence.BayesEvidenceSettings) -> Any:
    kept = _LEARNER.get(id(s))
    if kept is None or kept[0] is not s:
        if len(_LEARNER) >= 64:
            _LEARNER.clear()
        kept = _LEARNER[id(s)] = (s, evidence.learner_settings(s))
    return kept[1]


def _share(s: evidence.BayesEvidenceSettings, still: list[float], learner: list[float]) -> float:
    """`evidence.learner_share` for one subject."""

    def total(log_evidence: list[float]) -> float:
        top = max(log_evidence)
        return top + math.log(math.fsum(math.exp(e - top) for e in log_evidence))

    odds = total(learner) - total(still) - s.learner_prior
    return 0.5 * (1 + math.tanh(0.5 * odds))


def _mixture(share: float, still: tuple[float, float], learner: tuple[float, float]):
    """`evidence.mixture` for one subject."""
    theta_hat = still[0] + share * (learner[0] - still[0])
    variance = (1 - share) * (still[1] ** 2 + (still[0] - theta_hat) ** 2)
    variance = variance + share * (learner[1] ** 2 + (learner[0] - theta_hat) ** 2)
    return theta_hat, min(math.sqrt(variance), 1.6)


def _tried(s: evidence.BayesEvidenceSettings, theta_hat: float, sd: float, low: float, high: float):
    """`evidence.tried` for one subject."""
    a = s.dither_amplitude
    shown = min(max(theta_hat, max(low - a, s.theta_min)), min(high + a, s.theta_max))
    cut = theta_hat - shown
    return shown, min(math.sqrt(sd * sd + cut * cut), 1.6)


_FILTER = (*_SHARED, *_OWN)
"""A filter's fields, in the state `learned` hands it: the shared ones, then its own."""
_STILL_OWN = {"theta_hat": "still_hat", "uncertainty": "still_sd"}
_STILL_OF = operator.itemgetter(*_SHARED, *(_STILL_OWN.get(name, name) for name in _OWN))
_LEARNER_OF = operator.itemgetter(*_SHARED, *(f"learner_{name}" for name in _OWN))
_KEPT = (*_OWN, "first", "unit", "score_ref")
"""What the state after the reach takes of the still filter's (the learner's: `_OWN`)."""
_KEPT_OF, _OWN_OF = operator.itemgetter(*_KEPT), operator.itemgetter(*_OWN)
_LEARNER_FIELDS = tuple(f"learner_{name}" for name in _OWN)


def learned(s: evidence.BayesEvidenceSettings, st: dict[str, Any], score: float):
    """`evidence.learned` for one subject: each filter's (model, θ̂, sd, output parts), p."""
    still = dict(zip(_FILTER, _STILL_OF(st), strict=True))
    learner = dict(zip(_FILTER, _LEARNER_OF(st), strict=True))
    still = scalar.learn(s, still, score)
    learner = scalar.learn(_learner_settings(s), learner, score)
    return still, learner, _share(s, still[0]["log_evidence"], learner[0]["log_evidence"])


def finished(
    s: evidence.BayesEvidenceSettings,
    st: dict[str, Any],
    learnt: tuple,
    learner_estimate: tuple[float, float],
    check: tuple[float, float] | None = None,
):
    """`evidence.finished` for one subject: (the state after the reach, `base.StepResult`)."""
    (still, still_hat, still_sd, parts), (learner, learner_hat, learner_sd, lparts), share = learnt
    theta_hat, sd = _mixture(share, (still_hat, still_sd), learner_estimate)
    if check is not None:
        sd = float(misfit.widened(np.float64(sd), *check))
    wide = share < evidence.WIDE_BELOW_SHARE
    target, centre, next_theta, mode = scalar.move(s, st, theta_hat, sd, wide)
    low, high = min(st["tried_low"], st["theta"]), max(st["tried_high"], st["theta"])
    shown, shown_sd = _tried(s, theta_hat, sd, low, high)
    after = st | dict(zip(_KEPT, _KEPT_OF(still), strict=True))
    after.update(zip(_LEARNER_FIELDS, _OWN_OF(learner), strict=True))
    after |= {
        "iteration": st["iteration"] + 1,
        "theta": next_theta,
        "centre": centre,
        "target": target,
        "theta_hat": shown,
        "uncertainty": shown_sd,
        "still_hat": still_hat,
        "still_sd": still_sd,
        "learner_theta_hat": learner_hat,
        "learner_uncertainty": learner_sd,
        "learner_share": share,
        "tried_low": low,
        "tried_high": high,
    }
    mixed = ((1 - share) * a + share * b for a, b in zip(parts, lparts, strict=True))
    filtered, gradient, curvature = mixed
    result = base.StepResult(
        theta=next_theta,
        theta_hat=shown,
        filtered_score=filtered,
        gradient=gradient,
        curvature=curvature,
        mode=mode,
        uncertainty=shown_sd,
    )
    return after, result


def step(s: evidence.BayesEvidenceSettings, st: dict[str, Any], score: float):
    """`evidence.step` for one subject: (the state after the reach, `base.StepResult`)."""
    learnt = learned(s, st, score)
    _, learner_hat, learner_sd, _ = learnt[1]
    return finished(s, st, learnt, (learner_hat, learner_sd))


class ScalarBayesEvidence(scalar.ScalarBayesQuadratic):
    """`BayesEvidencePersonalizer`'s API for one session, on the scalar update."""

    kind = evidence.BayesEvidencePersonalizer.kind
    batched = evidence.BayesEvidencePersonalizer
    step = staticmethod(step)


def _kept_reaches(st: dict[str, Any], score: float) -> tuple[list[float], list[float]]:
    """`evidence_local.kept_reaches` for one subject."""
    cap = local.MAX_REACHES_KEPT
    thetas, scores = st["thetas"] + [st["theta"]], st["scores"] + [score]
    if len(thetas) > cap:
        thetas = thetas[-cap:]
    return thetas, scores[-cap:] if len(scores) > cap else scores


def local_step(s: evidence_local.BayesEvidenceLocalSettings, st: dict[str, Any], score: float):
    """`evidence_local.step` for one subject: the filters in plain floats, the refit the
    batched solve for this one session (the same array arithmetic as a batch's row)."""
    learnt = learned(s, st, score)
    (still, *_), (_, learner_hat, learner_sd, _), share = learnt
    thetas, kept = _kept_reaches(st, score)
    hat, sd, found = st["local_hat"], st["local_sd"], st["local_found"]
    wanted = share >= s.local_share and learner_sd < s.refine_below
    if evidence_local.refits(s, st["iteration"]):
        hat, sd, found = 0.0, 0.0, 0.0
        if wanted:
            centre = min(max(st["theta_hat"], min(thetas)), max(thetas))
            y = batched._standardised(np.array([kept]), still["score_ref"], still["unit"])
            fit, fit_sd = local.refined(
                s, np.array([centre]), np.array([thetas]), y, np.array([learner_hat])
            )
            if math.isfinite(fit[0]) and math.isfinite(fit_sd[0]):
                hat, sd, found = float(fit[0]), float(fit_sd[0]), 1.0
    use = wanted and found > 0
    after, result = finished(s, st, learnt, (hat, sd) if use else (learner_hat, learner_sd))
    after |= {"thetas": thetas, "scores": kept, "local_hat": hat, "local_sd": sd}
    return after | {"local_found": found}, result


class ScalarBayesEvidenceLocal(scalar.ScalarBayesQuadratic):
    """`BayesEvidenceLocalPersonalizer`'s API for one session, on the scalar update."""

    kind = evidence_local.BayesEvidenceLocalPersonalizer.kind
    batched = evidence_local.BayesEvidenceLocalPersonalizer
    step = staticmethod(local_step)


def _fit_share(s: learning_fit.BayesLearningFitSettings, iteration: int, filters, odds) -> float:
    """`learning_fit.share` for one subject (its tanh numpy's, on an array of one as there)."""
    if iteration < evidence_local.refits_from(s) or iteration > s.fit_evidence_until:
        return filters
    fit = 0.5 * (1 + float(np.tanh(np.array([0.5 * (odds - s.fit_prior)]))[0]))
    return filters if filters >= fit or filters != filters else fit  # np.maximum's, NaN kept


_FIT_OF = operator.itemgetter("local_hat", "local_sd", "local_found", "fit_odds")


def learning_step(s: learning_fit.BayesLearningFitSettings, st: dict[str, Any], score: float):
    """`learning_fit.step` for one subject: the filters in plain floats, the refit the
    batched fit for this one session (the same array arithmetic as a batch's row)."""
    learnt = learned(s, st, score)
    (still, still_hat, still_sd, parts), (_, learner_hat, learner_sd, lparts), filters = learnt
    thetas, kept = _kept_reaches(st, score)
    kept_fit = _FIT_OF(st)
    if evidence_local.refits(s, st["iteration"]):
        kept_fit = (0.0, 0.0, 0.0, 0.0)
        if filters >= s.refit_share or st["iteration"] <= s.fit_evidence_until:  # `wanted`
            fitted = learning_fit.refit(
                s,
                *(np.array([a]) for a in (st["theta_hat"], thetas, kept)),
                *(np.array([still[name]]) for name in ("score_ref", "unit")),
            )
            kept_fit = tuple(float(a[0]) for a in fitted)
    hat, sd, found, odds = kept_fit
    p = _fit_share(s, st["iteration"], filters, odds)
    side = (hat, sd) if found > 0 else (learner_hat, learner_sd)
    added, factor = st["misfit_added"], st["tail_factor"]
    if evidence_local.refits(s, st["iteration"]):
        theta_hat, _ = _mixture(p, (still_hat, still_sd), side)
        curvature = (1 - p) * parts[2] + p * lparts[2]
        check = learning_fit.checked(
            s,
            st["iteration"],
            *(np.array([a]) for a in (theta_hat, thetas, kept)),
            *(np.array([a]) for a in (still["score_ref"], still["unit"], curvature)),
        )
        added, factor = (float(a[0]) for a in check) if check else (0.0, 1.0)
    after, result = finished(s, st, (*learnt[:2], p), side, (added, factor))
    after.update(thetas=thetas, scores=kept, local_hat=hat, local_sd=sd)
    after.update(local_found=found, fit_odds=odds, misfit_added=added, tail_factor=factor)
    return after, result


class ScalarBayesLearningFit(scalar.ScalarBayesQuadratic):
    """`BayesLearningFitPersonalizer`'s API for one session, on the scalar update."""

    kind = learning_fit.BayesLearningFitPersonalizer.kind
    batched = learning_fit.BayesLearningFitPersonalizer
    step = staticmethod(learning_step)
