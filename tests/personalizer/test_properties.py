"""Properties that hold for every score sequence (hypothesis), for both personalizers."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from personalizer import (
    TUNINGS,
    BlackBoxPersonalizer,
    GreyBoxPersonalizer,
    create,
    from_state,
    task,
)

ALGORITHMS = [GreyBoxPersonalizer, BlackBoxPersonalizer]
finite_scores = st.lists(
    st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=60
)
plausible_scores = st.lists(st.floats(-50, 250), min_size=2, max_size=60)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@settings(max_examples=150, deadline=None)
@given(scores=finite_scores)
def test_theta_and_theta_hat_stay_in_bounds(algorithm, scores):
    p = algorithm()
    a = p.settings.dither_amplitude
    for score in scores:
        with np.errstate(all="ignore"):
            theta = p.update(score)
        assert 0.8 <= theta <= 2.4 and theta == p.theta
        assert 0.8 + a <= p.theta_hat <= 2.4 - a


@pytest.mark.parametrize("name", list(TUNINGS))
@settings(max_examples=50, deadline=None)
@given(
    scores=plausible_scores,
    bad=st.sampled_from([math.nan, math.inf, -math.inf, "12", None, [1.0], True]),
)
def test_a_non_finite_score_raises_and_changes_nothing(name, scores, bad):
    p = create(name)
    for score in scores:
        p.update(score)
    before, last = json.dumps(p.state), p.last
    with pytest.raises(ValueError):
        p.update(bad)
    assert json.dumps(p.state) == before and p.last is last


@pytest.mark.parametrize("name", list(TUNINGS))
@settings(max_examples=40, deadline=None)
@given(scores=plausible_scores, data=st.data())
def test_resuming_from_state_continues_bit_identically(name, scores, data):
    split = data.draw(st.integers(0, len(scores)))
    uninterrupted = create(name)
    thetas = [uninterrupted.update(s) for s in scores]
    first = create(name)
    for s in scores[:split]:
        first.update(s)
    resumed = from_state(json.loads(json.dumps(first.state)))
    assert type(resumed) is type(uninterrupted)
    assert [resumed.update(s) for s in scores[split:]] == thetas[split:]
    assert resumed.theta_hat == uninterrupted.theta_hat
    assert resumed.state == uninterrupted.state


def test_a_state_of_another_kind_is_refused():
    with pytest.raises(ValueError, match="cannot resume"):
        GreyBoxPersonalizer.from_state(BlackBoxPersonalizer().state)


@pytest.mark.parametrize("name", ["grey-box", "black-box", "bayes-quadratic", "bo"])
@pytest.mark.parametrize("bounds", [{"theta_min": 0.49}, {"theta_max": 3.01}])
def test_a_tuning_cannot_pass_the_hard_limits(name, bounds):
    with pytest.raises(ValueError, match="must lie within"):
        create(name, **bounds)


@pytest.mark.parametrize("name", ["grey-box", "black-box", "bayes-quadratic", "bo"])
def test_a_tuning_may_widen_its_range_to_the_hard_limits(name):
    p = create(name, theta_min=task.THETA_HARD_MIN, theta_max=task.THETA_HARD_MAX)
    assert (p.settings.theta_min, p.settings.theta_max) == (0.5, 3.0)
    assert task.THETA_HARD_MIN <= p.update(100.0) <= task.THETA_HARD_MAX


def test_a_list_valued_setting_from_json_works_like_a_tuple():
    p = create("grey-box", observer_gain=[1.5, 0.25, 0.25, 2.0, -2.0])
    assert p.settings == GreyBoxPersonalizer().settings
    p.update(100.0)
