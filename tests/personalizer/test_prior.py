"""The warm start: every registered personalizer takes a `Prior`, or says it ignores it."""

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from personalizer import TUNINGS, Prior, create, from_state, task

PRIOR = Prior(theta=1.7, sd=0.05)


@pytest.mark.parametrize("name", list(TUNINGS))
def test_a_prior_sets_the_start_and_shapes_the_belief_exactly_when_uses_prior(name):
    warm = create(name, prior=PRIOR)
    there = create(name, theta_0=PRIOR.theta)  # the same start, no belief
    assert isinstance(type(warm).uses_prior, bool)
    assert warm.settings.theta_0 == PRIOR.theta
    probe = getattr(warm.settings, "dither_amplitude", 0.0)
    assert abs(warm.theta - PRIOR.theta) <= probe + 1e-12
    if type(warm).uses_prior:
        assert warm.state != there.state
    else:
        assert warm.state == there.state


@pytest.mark.parametrize("name", list(TUNINGS))
def test_a_prior_survives_a_restart(name):
    p = create(name, prior=PRIOR)
    for score in (120.0, 131.0, 118.5):
        p.update(score)
    resumed = from_state(json.loads(json.dumps(p.state)))
    assert [resumed.update(s) for s in (125.0, 140.0)] == [p.update(s) for s in (125.0, 140.0)]


@pytest.mark.parametrize("name", list(TUNINGS))
@settings(max_examples=15, deadline=None)
@given(
    prior_theta=st.floats(0.8, 2.4),
    prior_sd=st.floats(0.01, 1.0),
    reaches=st.lists(
        st.tuples(st.floats(-50, 250), st.none() | st.floats(0.8, 2.4)), min_size=1, max_size=40
    ),
)
def test_with_any_prior_and_held_reaches_theta_stays_in_the_safe_range(
    name, prior_theta, prior_sd, reaches
):
    p = create(name, prior=Prior(prior_theta, prior_sd))
    lo, hi = p.settings.theta_min, p.settings.theta_max  # the tuning's range (paper-as-run: 2.6)
    assert lo >= task.THETA_HARD_MIN and hi <= task.THETA_HARD_MAX
    assert lo <= p.theta <= hi
    for score, held in reaches:
        theta = p.update(score, theta=held)
        assert lo <= theta <= hi and theta == p.theta and math.isfinite(p.theta_hat)
        assert lo <= p.theta_hat <= hi
