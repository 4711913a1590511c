"""Open-loop replay of a recorded session with any personalizer."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import TUNINGS, create
from personalizer.open_loop import proposals
from tests.personalizer.sessions import plain_session


def test_the_controller_that_ran_proposes_the_recorded_theta():
    thetas, scores, _ = plain_session()
    proposed = proposals("paper-as-run", thetas, scores)
    assert_allclose(proposed, thetas, rtol=0, atol=1e-9)


def test_another_personalizer_runs_free_from_the_recorded_first_theta():
    thetas, scores, _ = plain_session()
    proposed = proposals("grey-box", thetas, scores)
    p = create("grey-box", theta_0=thetas[0])
    expected = [p.theta] + [p.update(s) for s in scores[:-1]]  # its own θ, the recorded scores
    assert list(proposed) == expected
    assert proposed[0] == pytest.approx(thetas[0], abs=0.02)  # θ_0 (its probe on top)
    assert np.abs(proposed - thetas).max() > 0.1  # not the θ that ran


def test_a_failed_reach_is_not_seen_and_its_theta_proposed_again():
    thetas, scores, _ = plain_session(reaches=40)
    with_failures = [None if i in (5, 6, 20) else s for i, s in enumerate(scores)]
    proposed = proposals("paper-as-run", thetas, with_failures)
    kept = [i for i in range(40) if i not in (5, 6, 20)]
    again = proposals("paper-as-run", thetas[kept], scores[kept])
    assert list(proposed[kept]) == list(again)  # as if the failed reaches never happened
    assert proposed[5] == proposed[6] == proposed[7] and proposed[20] == proposed[21]


def test_the_replay_keeps_to_the_range_it_is_given():
    thetas, scores, _ = plain_session()
    assert thetas.min() == 0.8  # the session that ran went down to its bound
    proposed = proposals("paper-as-run", thetas, scores, theta_min=0.9)
    assert proposed.min() == 0.9


@pytest.mark.parametrize("name", list(TUNINGS))
def test_every_personalizer_can_be_replayed_inside_a_range(name):
    thetas, scores, _ = plain_session()
    proposed = proposals(name, thetas, scores, theta_min=0.9, theta_max=2.3)
    assert len(proposed) == len(thetas) and proposed.min() >= 0.9 and proposed.max() <= 2.3


@pytest.mark.parametrize(
    ("thetas", "scores", "limits", "message"),
    [
        ([1.0, 1.1], [-20.0], {}, "one recorded θ per recorded score"),
        ([], [], {}, "at least one reach"),
        ([2.5, 2.5], [-20.0, -21.0], {}, "outside the range"),
        ([1.0, 1.0], [-20.0, float("nan")], {}, "finite"),  # even the last, never fed,
        ([1.0], [-20.0], {"theta_max": 3.5}, "must lie within"),
    ],
)
def test_a_replay_it_cannot_make_is_refused(thetas, scores, limits, message):
    with pytest.raises(ValueError, match=message):
        proposals("grey-box", thetas, scores, **limits)


def test_an_unknown_personalizer_is_refused():
    with pytest.raises(ValueError, match="unknown personalizer"):
        proposals("newton", [1.0], [-20.0])
