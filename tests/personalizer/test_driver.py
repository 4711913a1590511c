"""The one closed-loop driver: every caller gets the same first estimate, θ*
and regret per reach, and the oracle follows an optimum that moves."""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from personalizer import SUBJECTS, TUNINGS, GreyBoxPatient, create, oracle, run, run_batch
from personalizer.kinematic import Arm
from personalizer.kinematic_map import ScoreMap, sessions
from personalizer.scenarios import SCENARIOS, TUNING


def test_the_first_estimate_is_the_personalizers_own_for_every_caller():
    # the kinematic sessions used to pass θ_0 where the benchmark used the initial θ̂
    algorithm, settings = TUNINGS["bayes-quadratic"]
    expected = algorithm.initial_state(settings, 1).theta_hat  # the prior's mean, not θ_0
    one = run(GreyBoxPatient(SUBJECTS["A"], seed=1), create("bayes-quadratic"), 5)
    many = run_batch(GreyBoxPatient([SUBJECTS["A"]] * 3, seed=1), algorithm, settings, 5)
    kinematic = sessions(Arm(), ScoreMap.measure(Arm(), reaches=3), "bayes-quadratic", 2, 5)
    assert abs(expected[0] - settings.theta_0) > 0.3
    assert one.initial_theta_hat == expected[0]
    assert_array_equal(many.initial_theta_hat, np.repeat(expected, 3))
    assert_array_equal(kinematic.initial_theta_hat, np.repeat(expected, 2))


def test_regret_and_theta_star_are_those_of_each_reach():
    patient = SCENARIOS["jump"].patient(TUNING, people=3, seeds=1, noise_scale=0)
    traj = run_batch(patient, *TUNINGS["bayes-quadratic"], iterations=150)
    fresh = SCENARIOS["jump"].patient(TUNING, people=3, seeds=1, noise_scale=0)
    assert_array_equal(traj.theta_star[:75], np.broadcast_to(fresh.theta_star, (75, 3)))
    assert np.all(np.abs(traj.theta_star[75:] - fresh.theta_star) > 0.29)
    assert_allclose(
        traj.regret[0], fresh.preference(fresh.theta_star) - fresh.preference(traj.theta[0])
    )
    assert np.all(traj.regret >= -1e-9)


def test_the_oracle_follows_a_jumping_optimum_at_the_step_limit():
    patient = SCENARIOS["jump"].patient(TUNING, people=5, seeds=1)
    traj = oracle.run(patient, iterations=150)
    assert np.abs(np.diff(traj.theta, axis=0)).max() <= 0.1 + 1e-12
    assert_allclose(traj.theta[-1], traj.theta_star[-1])
    assert_allclose(traj.theta[79], traj.theta_star[79])  # 0.3 away at reach 76: there by 79
    assert np.all(traj.uncertainty == 0)
