import math

import pytest
from numpy.testing import assert_allclose

from personalizer import task


def test_score_of_a_perfect_fast_reach_is_both_terms_at_their_maximum():
    assert_allclose(task.score(0.0, 0.2), 100.0 + 16.67 * 3 / 0.5)


def test_score_follows_the_paper_formula():
    # e = 2 cm, t = 1.5 s: 0.25·100/4 + 16.67·3/1.5
    assert_allclose(task.score(2.0, 1.5), 6.25 + 33.34)


@pytest.mark.parametrize(
    ("error", "time"), [(math.nan, 1.0), (1.0, math.inf), (-0.1, 1.0), (1.0, -1.0), (1.0, 3.01)]
)
def test_score_refuses_what_is_not_a_scored_reach(error, time):
    with pytest.raises(ValueError):
        task.score(error, time)


def test_clamp_theta_keeps_the_safe_range():
    assert task.clamp_theta(5.0) == task.THETA_MAX
    assert task.clamp_theta(-1.0) == task.THETA_MIN
    assert task.clamp_theta(1.3) == 1.3
