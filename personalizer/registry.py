"""Personalizers by name, and resuming any of them from a stored state."""

import functools
from typing import Any

from personalizer import base, task
from personalizer.bayes_evidence import BayesEvidencePersonalizer, BayesEvidenceSettings
from personalizer.bayes_evidence_local import (
    BayesEvidenceLocalPersonalizer,
    BayesEvidenceLocalSettings,
)
from personalizer.bayes_learning_fit import (
    BayesLearningFitPersonalizer,
    BayesLearningFitSettings,
)
from personalizer.bayes_local import BayesLocalPersonalizer, BayesLocalSettings
from personalizer.bayes_quadratic import BayesQuadraticPersonalizer, BayesQuadraticSettings
from personalizer.bayesopt import BayesOptPersonalizer, BayesOptSettings
from personalizer.blackbox import BlackBoxPersonalizer, BlackBoxSettings
from personalizer.greybox import PAPER, GreyBoxPersonalizer, GreyBoxSettings
from personalizer.paper_as_run import PaperAsRunPersonalizer, PaperAsRunSettings

TUNINGS: dict[str, tuple[type[base.Personalizer], base.Settings | base.Limits]] = {
    "grey-box": (GreyBoxPersonalizer, GreyBoxSettings()),
    "paper": (GreyBoxPersonalizer, PAPER),
    "paper-as-run": (PaperAsRunPersonalizer, PaperAsRunSettings()),
    "black-box": (BlackBoxPersonalizer, BlackBoxSettings()),
    "bo": (BayesOptPersonalizer, BayesOptSettings()),
    "bo-limited": (BayesOptPersonalizer, BayesOptSettings(max_step=0.1)),
    "bayes-quadratic": (BayesQuadraticPersonalizer, BayesQuadraticSettings()),
    "bayes-learning": (
        BayesQuadraticPersonalizer,
        BayesQuadraticSettings(learning_weight=10.0, sigma_weight=0.5),
    ),
    "bayes-local": (
        BayesLocalPersonalizer,
        BayesLocalSettings(learning_weight=10.0, sigma_weight=0.5),
    ),
    "bayes-evidence": (BayesEvidencePersonalizer, BayesEvidenceSettings()),
    "bayes-evidence-local": (
        BayesEvidenceLocalPersonalizer,
        BayesEvidenceLocalSettings(explore_floor=0.055, explore_scale=1.9),
    ),
    "bayes-learning-fit": (
        BayesLearningFitPersonalizer,
        BayesLearningFitSettings(
            explore_floor=0.055, explore_scale=1.9, change_cost_gate=5.0, wide_probe=0.22
        ),
    ),
}
"""Each named personalizer: its algorithm and settings. `DEFAULT` is the product's.

- ``bayes-quadratic``: the patient's quadratic map learnt from the whole session;
- ``bayes-learning``: the same for a patient who learns the task during the session: the
  first 30 reaches count less (their noise is taken as up to 11× larger) and the noise prior
  weighs half a reach (`bayes_quadratic`, "learning");
- ``bayes-local``: ``bayes-learning``'s filter, its estimate replaced by a quadratic refitted
  near θ̂ (kernel-weighted, with or without learning terms, lag 0 or 1: `bayes_local`);
- ``bayes-evidence``: ``bayes-quadratic`` and ``bayes-learning`` side by side on the same
  reaches, weighed by their evidence (how well each predicted the session's scores), so a
  patient who learns gets the second and one who does not the first (`bayes_evidence`);
- ``bayes-evidence-local``: ``bayes-evidence`` whose learner side, once the evidence gives
  it the patient and its filter is fairly sure, is ``bayes-local``'s refit near θ̂
  (`bayes_evidence_local`), and whose targets keep spreading once it has settled (an
  exploration floor f_T = 0.055 at s_T = 1.9: `bayes_quadratic`, "Moving optima");
- ``bayes-learning-fit``: ``bayes-evidence`` whose learner side is a local quadratic fitted
  as one map scaled by a learning factor that the session's scores estimate (a patient who
  does not learn is factor 1), and whose own evidence may give it a learner from reach 10
  (`bayes_learning_fit`, `learning_fit`); the same exploration floor, and where the
  filters' κ shows that a change of θ costs the patient (5 sds below 0) only a fall of the
  scores counts as a moved θ* (`bayes_quadratic`, "change detection"); from reach 31 its
  targets are at least 0.22 from θ̂, except where that κ reads such a cost or the
  evidence a learner (`bayes_quadratic`, "Wide probes");
- ``grey-box``: the paper's grey-box extremum seeker, product tuning; ``paper``: as printed;
- ``paper-as-run``: the extremum seeker the paper's authors ran in their study (`paper_as_run`);
- ``black-box``: the earlier black-box extremum seeker the paper compares against;
- ``bo`` / ``bo-limited``: Bayesian optimisation (GP-UCB), free / at the 0.1 step limit.
"""

PLAIN_WORDS: dict[str, tuple[str, str]] = {
    "bayes-quadratic": (
        "Preference curve",
        "Learns how the patient's score changes with θ from every reach and moves toward the "
        "best, at most 0.1 a reach.",
    ),
    "bayes-learning": (
        "Preference curve, learning patient",
        "The preference curve for a patient still learning the task: the first reaches count "
        "less; moves at most 0.1 a reach.",
    ),
    "bayes-local": (
        "Preference curve, local",
        "The preference curve for a learning patient, its best θ read from the reaches near "
        "it; moves at most 0.1 a reach.",
    ),
    "bayes-evidence": (
        "Preference curve, learning or not",
        "The preference curve for a patient learning the task or not, whichever the scores "
        "show; moves at most 0.1 a reach.",
    ),
    "bayes-evidence-local": (
        "Preference curve, learning or not, local",
        "The preference curve, learning or not; a learner's best θ read from the reaches "
        "near it; moves at most 0.1 a reach.",
    ),
    "bayes-learning-fit": (
        "Preference curve, learning fitted",
        "The preference curve, learning or not; early reaches read as the same curve, "
        "scaled; moves at most 0.1 a reach.",
    ),
    "grey-box": (
        "Paper's method, tuned",
        "The published method: a small wiggle around θ shows which way the score improves; "
        "our tuning.",
    ),
    "paper": (
        "Paper's method, as published",
        "The same method with the settings printed in the paper, to compare with the study.",
    ),
    "paper-as-run": (
        "Paper's method, as its authors ran it",
        "The controller of the published study, to replay or compare with it; it may set θ "
        "up to 2.6.",
    ),
    "black-box": (
        "Earlier method",
        "The older method the paper compares against; slower to find the best θ.",
    ),
    "bo": (
        "Bayesian optimisation, free steps",
        "A research reference: may jump anywhere in the range (in a session, at most the "
        "session's step a reach).",
    ),
    "bo-limited": (
        "Bayesian optimisation, small steps",
        "The research reference, kept to steps of at most 0.1 a reach.",
    ),
}
"""What the dashboard calls each personalizer, and what it does in one line, for a clinician."""

DEFAULT = "bayes-learning-fit"
"""The product's default: on the held-out populations (150 reaches, each person's own noise) it
ends 97.0 % of the `realistic` sessions within ±0.1 of θ* and 85.6 % at 60 reaches
(``bayes-evidence-local``, the default before: 94.7 %, 57.0 %), settling at reach 41 (67),
and, with its wide probes, 95.8 % of the stationary ones, settling at reach 33 (92.5 %, 33);
docs/measurements.md, "The realistic family" and "The default's wide probes". A tuning of
its own: its state keeps the fit's last estimate and evidence, which a stored
``bayes-evidence-local`` session has not."""


def create(
    name: str | None = None,
    *,
    prior: base.Prior | None = None,
    safe_range: task.SafeRange | None = None,
    **overrides: Any,
) -> base.Personalizer:
    """A new personalizer by name (None: the product's default), settings overridable, started
    from an earlier session's `prior` if given (see `base.Prior`), kept to `safe_range` if
    given (its range and step are then not overridable: they are the session's)."""
    name = DEFAULT if name is None else name
    if name not in TUNINGS:
        raise ValueError(f"unknown personalizer {name!r}; choose from {sorted(TUNINGS)}")
    algorithm, settings = TUNINGS[name]
    if safe_range is not None:
        taken = sorted(set(overrides) & set(base.RANGE_FIELDS))
        if taken:
            raise ValueError(f"{taken[0]} is the session's, not the personalizer's")
        overrides |= base.range_settings(algorithm.settings_type, safe_range)
    return algorithm(settings, prior=prior, **overrides)


@functools.lru_cache(maxsize=256)
def limits_that_bind(name: str, safe_range: task.SafeRange) -> tuple[str, ...]:
    """Where a session's `safe_range` keeps the tuning `name` from what it does on its own,
    in plain words (empty when the session leaves it as it is). Cached: every reach's event
    says it, and clinics use a handful of ranges (bounded: a range is any three numbers).

    A tuning's own range and step are its defaults; a session replaces them with the clinic's
    (`create(..., safe_range=...)`), and the live path limits every step to the session's.
    """
    if name not in TUNINGS:
        return []
    _, own = TUNINGS[name]
    said = []
    if safe_range.theta_min > own.theta_min:
        said.append(
            f"θ is kept at or above {safe_range.theta_min:g}; the method on its own goes down to "
            f"{own.theta_min:g}"
        )
    if safe_range.theta_max < own.theta_max:
        said.append(
            f"θ is kept at or below {safe_range.theta_max:g}; the method on its own goes up to "
            f"{own.theta_max:g}"
        )
    own_step = getattr(own, "max_step", None)
    if own_step is None or own_step > safe_range.max_step:
        alone = "has no step limit" if own_step is None else f"steps up to {own_step:g}"
        said.append(f"θ moves at most {safe_range.max_step:g} a reach; the method alone {alone}")
    return tuple(said)


def from_state(state: dict[str, Any]) -> base.Personalizer:
    """Any personalizer resumed from its `state` (dispatch on ``state["kind"]``)."""
    kinds = {cls.kind: cls for cls, _ in TUNINGS.values()}
    if state.get("kind") not in kinds:
        raise ValueError(f"unknown personalizer kind {state.get('kind')!r}")
    return kinds[state["kind"]].from_state(state)
