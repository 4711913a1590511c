"""The Bayesian quadratic-map personalizer: the map learnt from the session, and what real
people do.

Each robustness test runs the same 200 seeded sessions (40 people of the tuning population, 5
noise seeds) with and without the part of the model that handles the disturbance, so the
test shows what that part buys. Thresholds leave a margin over the measured values (in the
comments) so that a change of rounding does not flip them; the README has the full benchmark.
"""

import dataclasses
import math

import numpy as np
import pytest

from personalizer import (
    SUBJECTS,
    BayesQuadraticPersonalizer,
    BayesQuadraticSettings,
    GreyBoxPatient,
    Subject,
    population,
    run_batch,
)
from personalizer.bayes_quadratic import initial_state, step

DEFAULT = BayesQuadraticSettings()
PEOPLE = [person for person in population(40, seed=1) for _ in range(5)]
THETA_STAR = GreyBoxPatient(PEOPLE).theta_star


class DriftingPatient(GreyBoxPatient):
    """θ* moves by `drift` θ units per reach (people keep learning during a session)."""

    def __init__(self, *args, drift: float, **kwargs):
        super().__init__(*args, **kwargs)
        self.drift, self.reaches = drift, 0

    def preference(self, theta):
        return super().preference(theta - self.drift * self.reaches)

    def reach(self, theta):
        score = super().reach(theta)
        self.reaches += 1
        return score


class ClumsyPatient(GreyBoxPatient):
    """A share of reaches go wrong and score `size` points lower (seeded)."""

    def __init__(self, *args, share: float = 0.05, size: float = -150.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.share, self.size = share, size
        self._mishaps = np.random.default_rng(7)

    def reach(self, theta):
        wrong = self._mishaps.random(len(self.subjects)) < self.share
        return super().reach(theta) + self.size * wrong


class UnsettledPatient(GreyBoxPatient):
    """Any change of θ costs `cost` points per 0.1 of change, half of it left a reach later.

    Unlike the grey-box undershoot, the cost does not depend on the direction of the change.
    """

    def __init__(self, *args, cost: float = 30.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.cost, self._previous, self._penalty = cost, None, 0.0

    def reach(self, theta):
        theta = np.broadcast_to(np.asarray(theta, dtype=float), (len(self.subjects),)).copy()
        if self._previous is not None:
            self._penalty = 0.5 * self._penalty + self.cost * np.abs(theta - self._previous) / 0.1
        self._previous = theta
        return super().reach(theta) - self._penalty


def final_errors(patient, settings=DEFAULT, theta_star=THETA_STAR):
    traj = run_batch(patient, BayesQuadraticPersonalizer, settings, iterations=150)
    return np.abs(traj.theta_hat[-1] - theta_star), traj


def test_the_first_reach_is_at_theta_0_and_the_first_estimate_is_the_priors():
    p = BayesQuadraticPersonalizer()
    assert p.theta == 1.0 and p.iteration == 1
    assert abs(p.theta_hat - 1.6) < 0.05  # the prior: θ* anywhere in [0.8, 2.4]
    assert p.state["uncertainty"] > 0.3


@pytest.mark.parametrize("name", ["A", "B"])
def test_noise_free_it_finds_the_papers_subjects_within_a_few_dozen_reaches(name):
    patient = GreyBoxPatient([SUBJECTS[name]], noise_scale=0)
    errors = np.abs(
        run_batch(patient, BayesQuadraticPersonalizer, DEFAULT).theta_hat[:, 0]
        - SUBJECTS[name].theta_star
    )
    assert errors[-1] < 0.01  # measured: 0.002 (A), 0.003 (B)
    assert np.all(errors[30:] < 0.1)  # settled by reach 24 (A) and 18 (B)


def test_at_own_noise_the_uncertainty_shrinks_and_is_honest():
    patient = GreyBoxPatient(PEOPLE, seed=3)
    state = initial_state(DEFAULT, len(PEOPLE))
    sds, theta = [], state.theta
    for _ in range(150):
        state, out = step(DEFAULT, state, patient.reach(theta))
        theta = out.theta
        sds.append(out.uncertainty)
    sds = np.array(sds)
    assert np.median(sds[10]) > 2 * np.median(sds[-1])
    errors = np.abs(state.theta_hat - THETA_STAR)
    covered = np.mean(errors <= 2 * sds[-1])
    assert 0.85 <= covered <= 1.0  # a 2-sd interval holds θ* in about 95 % of sessions
    assert np.mean(errors <= 0.1) > 0.9  # measured: 93.0 %, 2-sd coverage 97.5 %


def test_outliers_a_reach_that_went_wrong_counts_for_little():
    clean, _ = final_errors(GreyBoxPatient(PEOPLE, seed=3))
    robust, _ = final_errors(ClumsyPatient(PEOPLE, seed=3))
    gaussian, _ = final_errors(
        ClumsyPatient(PEOPLE, seed=3), dataclasses.replace(DEFAULT, outlier_dof=math.inf)
    )
    # 5 % of reaches 150 points low. Measured median errors: clean 0.026, Student-t 0.036,
    # Gaussian 0.083; within ±0.1: 93.0 %, 88.5 %, 57.0 %.
    assert np.median(robust) < 1.5 * np.median(clean)
    assert np.median(gaussian) > 1.5 * np.median(robust)
    assert np.mean(robust <= 0.1) > 0.8 > np.mean(gaussian <= 0.1)


def test_a_slow_drift_of_the_optimum_is_followed():
    drift = 0.001  # θ* moves 0.15 over the session
    moved = THETA_STAR + drift * 149
    tracking, _ = final_errors(DriftingPatient(PEOPLE, seed=3, drift=drift), theta_star=moved)
    static, _ = final_errors(
        DriftingPatient(PEOPLE, seed=3, drift=drift),
        dataclasses.replace(DEFAULT, drift=0.0, change_drift=0.0, change_threshold=math.inf),
        theta_star=moved,
    )
    # measured: median error 0.099 with the drift model and change detection, 0.107 with
    # neither; within ±0.1: 50.5 %, 43.5 %
    assert np.median(tracking) < 0.1 and np.median(tracking) < np.median(static)
    assert np.mean(tracking <= 0.1) > np.mean(static <= 0.1) + 0.05


def test_the_first_reaches_after_a_change_of_theta_being_worse_is_learnt_not_mistaken():
    plain, _ = final_errors(GreyBoxPatient(PEOPLE, seed=3))
    modelled, _ = final_errors(UnsettledPatient(PEOPLE, seed=3))
    ignored, _ = final_errors(
        UnsettledPatient(PEOPLE, seed=3), dataclasses.replace(DEFAULT, novelty_prior_std=1e-3)
    )
    # measured median errors: 0.026 undisturbed, 0.026 with κ learnt, 0.051 with κ held at 0
    assert np.median(modelled) < 1.3 * np.median(plain)
    assert np.median(ignored) > 1.3 * np.median(modelled)


def test_the_evidence_picks_the_adaptation_that_undershoots_for_a_person_who_does():
    det, trace, undershoot = 0.05, 0.4, -0.3  # Γ0 < 0 as for subject B, but stronger
    person = Subject(
        lam=SUBJECTS["A"].lam,
        phi=((0, 1), (-det, trace)),
        gamma=(undershoot, det + (1 - trace) * (1 - undershoot)),  # unity gain
        sigma=5.0,
    )
    patient = GreyBoxPatient(person, seed=1)
    p = BayesQuadraticPersonalizer()
    for _ in range(150):
        p.update(patient.reach(p.theta))
    evidence = np.array(p.state["log_evidence"])
    assert DEFAULT.lag_feedthrough[int(np.argmax(evidence))] < 0  # measured: by 18 nats and more
    assert abs(p.theta_hat - person.theta_star) < 0.05


def test_a_subject_does_not_depend_on_who_else_is_in_the_batch():
    # noise-free: a noise generator shared by the batch draws differently for other batch sizes
    alone = run_batch(
        GreyBoxPatient(PEOPLE[:1], noise_scale=0), BayesQuadraticPersonalizer, DEFAULT
    )
    crowd = run_batch(
        GreyBoxPatient(PEOPLE[:30], noise_scale=0), BayesQuadraticPersonalizer, DEFAULT
    )
    np.testing.assert_array_equal(alone.theta[:, 0], crowd.theta[:, 0])
    np.testing.assert_array_equal(alone.theta_hat[:, 0], crowd.theta_hat[:, 0])


@pytest.mark.parametrize(("score", "side"), [(200.0, 0), (20.0, 1)])
def test_where_a_change_of_theta_costs_only_a_fall_of_the_scores_counts_as_a_change(score, side):
    # κ set far below 0 (10 of its sds), the belief closed: one reach far above (side 0) or
    # below (side 1) the prediction moves that side of the CUSUM, the upward one not where
    # the gate reads the cost
    rises = {}
    for gate in (0.0, 5.0):
        settings = dataclasses.replace(DEFAULT, change_cost_gate=gate)
        state = initial_state(settings, 1)
        for first in (100.0, 90.0, 110.0, 95.0):  # the unit S
            state, _ = step(settings, state, np.array([first]))
        mean, cov = state.mean.copy(), state.cov.copy()
        mean[..., 3], cov[..., 3, :], cov[..., :, 3] = -1.0, 0.0, 0.0
        cov[..., 3, 3] = 0.01
        state = dataclasses.replace(state, mean=mean, cov=cov, uncertainty=np.array([0.05]))
        state, _ = step(settings, state, np.array([score]))
        rises[gate] = state.cusum[0, side]
    assert rises[0.0] > 1.0
    assert (rises[5.0] == 0.0) if side == 0 else (rises[5.0] == rises[0.0])
