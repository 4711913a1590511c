"""The Bayesian-optimisation baseline: an exact GP on a grid, free or step-limited."""

import numpy as np
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, BayesOptPersonalizer, BayesOptSettings, GreyBoxPatient, run
from personalizer.bayesopt import _grid, _observe

SETTINGS = BayesOptSettings()


def test_the_grid_posterior_is_the_exact_gp_regression():
    grid, prior = _grid(SETTINGS)
    index = np.array([10, 40, 10, 55])
    y = np.array([5.0, 60.0, -3.0, 40.0])
    mean, cov = np.zeros((1, len(grid))), prior[None].copy()
    for k, value in zip(index, y, strict=True):
        mean, cov = _observe(SETTINGS, mean, cov, np.array([k]), np.array([value]))
    gram = prior[np.ix_(index, index)] + SETTINGS.noise_std**2 * np.eye(len(index))
    cross = prior[:, index]
    assert_allclose(mean[0], cross @ np.linalg.solve(gram, y), atol=1e-9)
    assert_allclose(cov[0], prior - cross @ np.linalg.solve(gram, cross.T), atol=1e-7)


def test_a_score_is_attributed_to_the_synergy_of_the_reach_before():
    p = BayesOptPersonalizer()
    first = p.theta
    p.update(100.0)  # practised at θ_1: the first score shows θ_1 ...
    second = p.theta
    p.update(110.0)  # ... and so does the second (relative degree one)
    p.update(120.0)
    grid, _ = _grid(SETTINGS)
    assert [grid[int(k)] for k in p.state["observed"]] == [first, first, second]


def test_free_bo_jumps_and_step_limited_bo_walks():
    free = run(GreyBoxPatient(SUBJECTS["B"], seed=2), BayesOptPersonalizer(), 150)
    limited = run(GreyBoxPatient(SUBJECTS["B"], seed=2), BayesOptPersonalizer(max_step=0.1), 150)
    assert np.abs(np.diff(free.theta)).max() > 0.5
    assert np.abs(np.diff(limited.theta)).max() <= 0.1 + 1e-12
    for traj in (free, limited):
        assert traj.theta.min() >= 0.8 and traj.theta.max() <= 2.4
    assert np.all(np.isnan(free.curvature))
