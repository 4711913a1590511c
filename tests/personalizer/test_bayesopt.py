"""The Bayesian-optimisation baseline: an exact GP on a grid, free or step-limited."""

import json

import numpy as np
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, BayesOptPersonalizer, BayesOptSettings, GreyBoxPatient, run
from personalizer.bayesopt import _grid, posterior

SETTINGS = BayesOptSettings()


def exact_gp(index, y):
    """The GP regression on the grid with the full kernel, as a textbook writes it."""
    _, prior, _ = _grid(SETTINGS)
    gram = prior[np.ix_(index, index)] + SETTINGS.noise_std**2 * np.eye(len(index))
    cross = prior[:, index]
    mean = cross @ np.linalg.solve(gram, y)
    return mean, np.sqrt(np.diag(prior - cross @ np.linalg.solve(gram, cross.T)))


def test_the_posterior_is_the_exact_gp_regression_and_a_score_shows_the_reach_before():
    p = BayesOptPersonalizer()
    grid, _, _ = _grid(SETTINGS)
    applied, scores = [], [100.0, 110.0, 125.0, 90.0, 131.0, 118.0]
    for score in scores:
        applied.append(p.theta)
        p.update(score)
    # relative degree one: the first score shows θ_1 (practised there), then each the θ before
    shown = [applied[0], *applied[:-1]]
    index = np.rint((np.array(shown) - 0.8) / SETTINGS.grid_step).astype(int)
    state = p._state
    mean, sd = posterior(SETTINGS, state.precision, state.information)
    exact_mean, exact_sd = exact_gp(index, np.array(scores) - scores[0])
    assert_allclose(mean[0], exact_mean, atol=1e-6)
    assert_allclose(sd[0], exact_sd, atol=1e-4)
    assert p.theta_hat == grid[np.argmax(exact_mean)]


def test_the_stored_state_does_not_grow_with_the_session():
    # A state that kept every observation would grow with the session (n² numbers in all).
    p = BayesOptPersonalizer(max_step=0.1)
    patient = GreyBoxPatient(SUBJECTS["A"], seed=1)
    shapes = []
    for reach in range(300):
        p.update(patient.reach(p.theta))
        if reach in (10, 299):
            state = json.loads(json.dumps(p.state))
            shapes.append({k: len(v) for k, v in state.items() if isinstance(v, list)})
    assert shapes[0] == shapes[1] and max(shapes[0].values()) <= 12


def test_free_bo_jumps_and_step_limited_bo_walks():
    free = run(GreyBoxPatient(SUBJECTS["B"], seed=2), BayesOptPersonalizer(), 150)
    limited = run(GreyBoxPatient(SUBJECTS["B"], seed=2), BayesOptPersonalizer(max_step=0.1), 150)
    assert np.abs(np.diff(free.theta)).max() > 0.5
    assert np.abs(np.diff(limited.theta)).max() <= 0.1 + 1e-12
    for traj in (free, limited):
        assert traj.theta.min() >= 0.8 and traj.theta.max() <= 2.4
    assert np.all(np.isnan(free.curvature))


def test_a_state_stored_before_issue_12_resumes_on_the_same_posterior():
    p = BayesOptPersonalizer(max_step=0.1)
    patient = GreyBoxPatient(SUBJECTS["B"], seed=4)
    applied, scores = [], []
    for _ in range(30):
        applied.append(p.theta)
        scores.append(patient.reach(p.theta))
        p.update(scores[-1])
    shown = [applied[0], *applied[:-1]]  # each score shows the θ of the reach before
    old = {k: v for k, v in p.state.items() if k not in ("precision", "information")}
    old["observed"] = [float(round((t - 0.8) / SETTINGS.grid_step)) for t in shown]
    old["scores"] = [s - scores[0] for s in scores]
    resumed = BayesOptPersonalizer.from_state(json.loads(json.dumps(old)))
    state, again = p._state, resumed._state
    assert_allclose(again.precision, state.precision, rtol=1e-12)
    assert_allclose(again.information, state.information, rtol=1e-9, atol=1e-12)
    assert resumed.theta == p.theta and resumed.iteration == p.iteration
