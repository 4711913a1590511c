"""The kinematic patient: geometry, the synergy over a reach, the θ → score map, learning."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import kinematic as k
from personalizer.kinematic_map import GRID, ScoreMap


def test_targets_are_23_cm_apart_at_chest_level_the_start_20_cm_in_front_of_the_chest():
    assert_allclose(k.END_TARGET - k.START_TARGET, [0, 0, 0.23])
    assert k.START_TARGET[1] == k.END_TARGET[1] == k.CHEST_Y
    assert_allclose(k.START_TARGET[2] - k.CHEST_Z, 0.20)


def test_forward_kinematics_of_known_postures():
    arm = k.Arm(upper_arm_m=0.3, forearm_m=0.4)
    hanging = k.hand_position(arm, np.array(0.0), np.array(0.0))
    assert_allclose(hanging, [k.SIDE_X, k.SHOULDER_Y - 0.7, k.SHOULDER_Z], atol=1e-12)
    forward = k.hand_position(arm, np.array(np.pi / 2), np.array(0.0))  # arm straight ahead
    assert_allclose(forward, [k.SIDE_X, k.SHOULDER_Y, k.SHOULDER_Z + 0.7], atol=1e-12)
    elbow_90 = k.hand_position(arm, np.array(0.0), np.array(np.pi / 2))  # forearm forward
    assert_allclose(elbow_90, [k.SIDE_X, k.SHOULDER_Y - 0.3, k.SHOULDER_Z + 0.4], atol=1e-12)


@pytest.mark.parametrize("arm", [k.Arm(), k.Arm(upper_arm_m=0.26, forearm_m=0.31)])
def test_start_posture_puts_the_hand_on_the_start_target(arm):
    alpha0, phi0 = k.start_posture(arm)
    assert_allclose(
        k.hand_position(arm, np.array(alpha0), np.array(phi0)), k.START_TARGET, atol=1e-12
    )
    assert phi0 > 0


def test_the_synergy_holds_along_the_sampled_trajectory():
    theta = 1.4
    reach = k.KinematicPatient(k.Arm(), seed=1).reach(theta, trajectory=True)
    shoulder, elbow = (np.array(reach.trajectory[name]) for name in ("shoulder", "elbow"))
    # dq_p/dt = θ·dq_r/dt with q_p the elbow extension (−φ): integrate both over the reach
    assert_allclose(-np.diff(elbow), theta * np.diff(shoulder), atol=1e-12)
    t = np.array(reach.trajectory["t"])
    assert_allclose(np.diff(t), 1 / 90, atol=1e-12)
    assert_allclose(t[-1], reach.reach_time_s, atol=1 / 90)
    assert_allclose(reach.trajectory["hand"][0], k.START_TARGET, atol=1e-12)
    end_error = np.linalg.norm(np.array(reach.trajectory["hand"][-1]) - k.END_TARGET)
    assert_allclose(100 * end_error, reach.end_error_cm, atol=0.05)


def test_a_reach_ending_outside_5_cm_is_discarded_and_not_scored():
    person = k.KinematicPatient(k.Arm(upper_arm_m=0.32, forearm_m=0.40), seed=3)
    person.theta_internal = 2.4
    outcomes = [person.reach(2.4) for _ in range(50)]
    assert any(r.discarded for r in outcomes)
    for r in outcomes:
        assert r.discarded == (r.end_error_cm > 5.0) and (r.score is None) == r.discarded


@pytest.fixture(scope="module")
def maps() -> dict[str, ScoreMap]:
    return {
        "default": ScoreMap.measure(k.Arm(), reaches=120),
        "short": ScoreMap.measure(k.Arm(upper_arm_m=0.28, forearm_m=0.33), reaches=120),
        "long": ScoreMap.measure(k.Arm(upper_arm_m=0.32, forearm_m=0.40), reaches=120),
    }


def test_the_map_has_an_interior_optimum_that_moves_with_the_person(maps):
    for score_map in maps.values():
        assert GRID[2] < score_map.theta_star < GRID[-3]
        assert score_map.mean.max() > score_map.mean[0] + 30
        assert score_map.mean.max() > score_map.mean[-1] + 30
    assert maps["long"].theta_star + 0.1 < maps["default"].theta_star
    assert maps["default"].theta_star + 0.05 < maps["short"].theta_star


def test_learning_makes_the_first_reaches_after_a_change_of_theta_worse():
    def errors_after_switch(seed):
        person = k.KinematicPatient(k.Arm(), seed=seed)
        for _ in range(30):
            person.reach(1.1)
        return [person.reach(1.4).end_error_cm for _ in range(12)]

    errors = np.array([errors_after_switch(seed) for seed in range(40)])
    first, adapted = errors[:, 0].mean(), errors[:, 8:].mean()
    assert first > 2 * adapted


def test_kinematic_patient_resumes_exactly():
    person = k.KinematicPatient(k.Arm(), seed=5)
    for theta in (1.0, 1.2):
        person.reach(theta)
    resumed = k.KinematicPatient.from_state(json.loads(json.dumps(person.state)))
    assert resumed.reach(1.3) == person.reach(1.3)


def test_the_default_personalizer_finds_the_kinematic_optimum(maps):
    from personalizer import create, run

    theta_star = maps["default"].theta_star
    errors = [
        abs(run(k.KinematicPatient(k.Arm(), seed=seed), create(), 150).theta_hat[-1] - theta_star)
        for seed in range(6)
    ]
    # θ* itself is measured from 120 noisy reaches per grid point: ±0.1 leaves room for both
    assert sum(e <= 0.1 for e in errors) >= 5, errors
