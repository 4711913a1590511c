"""Clinical limits and the personalizer API under any scores (hypothesis), for the model-based
personalizers.

For `BayesQuadraticPersonalizer`, `BayesEvidencePersonalizer` (two of its
filters, one policy) and the default `BayesEvidenceLocalPersonalizer` (the same, its learner
side refitted locally) the limits hold by construction: θ in [0.8, 2.4],
|θ_{i+1} − θ_i| ≤ 0.1 including the probe, and the probe |θ − C| ≤ a ≤ 0.05. Step-limited BO
keeps the same step limit; free BO is allowed to jump (that is its point) but stays in range.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from personalizer import (
    BayesOptPersonalizer,
    BayesOptSettings,
    BayesQuadraticPersonalizer,
    BayesQuadraticSettings,
    task,
)
from personalizer.bayes_evidence import BayesEvidencePersonalizer
from personalizer.bayes_evidence_local import BayesEvidenceLocalPersonalizer
from personalizer.bayes_learning_fit import BayesLearningFitPersonalizer

ROUNDING = 1e-12
PERSONALIZERS = {
    "bayes-quadratic": lambda: BayesQuadraticPersonalizer(),
    "bayes-quadratic, gaussian": lambda: BayesQuadraticPersonalizer(outlier_dof=math.inf),
    "bo-limited": lambda: BayesOptPersonalizer(BayesOptSettings(max_step=0.1)),
    "bo": lambda: BayesOptPersonalizer(),
    "bayes-evidence": lambda: BayesEvidencePersonalizer(),
    "bayes-evidence-local": lambda: BayesEvidenceLocalPersonalizer(refine_from=2, local_share=0.0),
    "bayes-learning-fit": lambda: BayesLearningFitPersonalizer(refine_from=2, refit_every=1),
}
LIMITED = (
    "bayes-quadratic",
    "bayes-quadratic, gaussian",
    "bo-limited",
    "bayes-evidence",
    "bayes-evidence-local",
    "bayes-learning-fit",
)
finite_scores = st.lists(
    st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=40
)
plausible_scores = st.lists(st.floats(-50, 250), min_size=2, max_size=40)


@pytest.mark.parametrize("name", list(PERSONALIZERS))
@settings(max_examples=40, deadline=None)
@given(scores=finite_scores)
def test_theta_stays_in_range_and_moves_at_most_the_step_limit(name, scores):
    p = PERSONALIZERS[name]()
    theta = p.theta
    assert theta == p.settings.theta_0
    for score in scores:
        with np.errstate(all="ignore"):
            new_theta = p.update(score)
        assert 0.8 <= new_theta <= 2.4 and new_theta == p.theta
        assert 0.8 <= p.theta_hat <= 2.4
        if name in LIMITED:
            assert abs(new_theta - theta) <= 0.1 + ROUNDING
        theta = new_theta


@pytest.mark.parametrize("algorithm", [BayesQuadraticPersonalizer, BayesEvidencePersonalizer])
@settings(max_examples=40, deadline=None)
@given(scores=finite_scores, amplitude=st.floats(0.001, 0.05))
def test_the_probe_never_exceeds_its_amplitude_and_the_uncertainty_is_reported(
    algorithm, scores, amplitude
):
    p = algorithm(dither_amplitude=amplitude)
    for score in scores:
        with np.errstate(all="ignore"):
            p.update(score)
        centre = p.state["centre"]
        assert abs(p.theta - centre) <= amplitude + ROUNDING
        assert p.last.uncertainty is not None and 0 <= p.last.uncertainty <= 1.6


@pytest.mark.parametrize(
    "overrides",
    [
        {"max_step": task.HARD_MAX_STEP + 0.01},
        {"max_step": 0},
        {"dither_amplitude": 0.06},
        {"lag_pole": (0.5,)},
    ],
)
def test_settings_outside_the_clinical_limits_are_refused(overrides):
    with pytest.raises(ValueError):
        BayesQuadraticSettings(**overrides)
