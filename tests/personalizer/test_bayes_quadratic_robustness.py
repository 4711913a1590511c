"""The default personalizer on patients who break its model, and its warm start.

Each test runs fixed seeded sessions of the tuning populations (`personalizer.scenarios`,
population seed 1: 40 people × 3 sessions) with and without the part of the model that
handles the disturbance, so the test shows what that part buys. Thresholds leave a margin
over the values measured (in the comments); the benchmark reports the held-out populations.
"""

import dataclasses
import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from personalizer import (
    BayesQuadraticPersonalizer,
    BayesQuadraticSettings,
    Prior,
    registry,
    verdict,
)
from personalizer.patients import GreyBoxPatient, Subject, population
from personalizer.scenarios import SCENARIOS, TUNING
from personalizer.simulate import run_batch

DEFAULT = BayesQuadraticSettings()
NO_CHANGE_DETECTION = dataclasses.replace(DEFAULT, change_threshold=math.inf, change_drift=0.0)
ISSUE_8_CANDIDATES = dataclasses.replace(
    DEFAULT, lag_feedthrough=(-0.2, 0.4, 0.9), lag_pole=(0.5, 0.4, 0.3)
)
BAND = 0.1


def sessions(scenario, settings=DEFAULT, priors=None):
    patient = SCENARIOS[scenario].patient(TUNING, people=40, seeds=3)
    iterations = SCENARIOS[scenario].iterations
    return run_batch(patient, BayesQuadraticPersonalizer, settings, iterations, priors)


def within(traj):
    return np.mean(np.abs(traj.theta_hat[-1] - traj.theta_star[-1]) <= BAND)


def settle_reach(traj):
    outside = np.abs(traj.theta_hat - traj.theta_star) > BAND
    last = np.where(outside.any(axis=0), len(outside) - np.argmax(outside[::-1], axis=0), 0)
    return np.median(np.where(outside[-1], np.inf, last + 1))


def coverage(traj):
    error = np.abs(traj.theta_hat[-1] - traj.theta_star[-1])
    return np.mean(error <= 2 * traj.uncertainty[-1])


def test_scores_in_other_units_give_the_same_sessions():
    reference = sessions("stationary")
    for scenario in ("scale-0.1", "scale-10", "offset"):
        other = sessions(scenario)
        # the same people and noise draws, scores 0.1·J, 10·J or J + 500: measured ≤ 2e-13
        assert np.max(np.abs(other.theta - reference.theta)) <= 1e-9
        assert np.max(np.abs(other.theta_hat - reference.theta_hat)) <= 1e-9
        np.testing.assert_allclose(other.uncertainty, reference.uncertainty, rtol=0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    # scores to 0.01 points, so that no offset rounds a difference of scores away
    scores=st.lists(st.integers(-5_000, 25_000).map(lambda k: k / 100), min_size=5, max_size=40),
    scale=st.floats(0.01, 100),
    offset=st.floats(-1e4, 1e4),
)
def test_any_scores_a_J_plus_b_give_the_same_theta_sequence(scores, scale, offset):
    # where the first N_S scores are all equal there is no spread to be the unit (module doc)
    assume(len(set(scores[: DEFAULT.unit_reaches])) > 1)
    plain, other = BayesQuadraticPersonalizer(), BayesQuadraticPersonalizer()
    for score in scores:
        assert abs(plain.update(score) - other.update(scale * score + offset)) <= 1e-9
        assert abs(plain.theta_hat - other.theta_hat) <= 1e-9


def test_an_accepted_theta_that_is_right_is_the_starting_belief_and_is_kept():
    cold = sessions("stationary")
    theta_star = cold.theta_star[0]
    rng = np.random.default_rng(11)
    accepted = theta_star + rng.uniform(-0.05, 0.05, len(theta_star))
    warm = sessions("stationary", priors=[Prior(float(t), 0.05) for t in accepted])
    assert np.all(warm.theta[0] == accepted)
    # the belief before any score is the accepted one: measured |θ̂ − θ_p| ≤ 0.0013, sd 0.050
    assert np.max(np.abs(warm.initial_theta_hat - accepted)) < 0.01
    assert np.all(np.abs(warm.uncertainty[0] - 0.05) < 0.003)
    kept = np.abs(warm.theta[:30] - accepted).max(axis=0) <= 0.15
    assert np.mean(kept) >= 0.9  # measured: 95.8 % (cold start: 0 %, it begins at θ_0 = 1)
    assert within(warm) >= within(cold)  # measured: 98.3 % and 90.0 %


def test_an_accepted_theta_that_has_moved_is_left_for_the_data():
    cold = sessions("stationary")
    theta_star = cold.theta_star[0]
    sign = np.where(np.random.default_rng(12).random(len(theta_star)) < 0.5, -1, 1)
    accepted = np.clip(theta_star + 0.3 * sign, 0.8, 2.4)
    warm = sessions("stationary", priors=[Prior(float(t), 0.05) for t in accepted])
    error_start = np.abs(accepted - theta_star)
    error_end = np.abs(warm.theta_hat[-1] - theta_star)
    # measured: the median error falls from 0.30 to 0.138, 39 % end within ±0.1 (cold: 90 %)
    assert np.median(error_end) < 0.6 * np.median(error_start)
    assert within(warm) > 0.3


def test_on_a_bound_the_uncertainty_is_never_zero():
    beyond = [
        Subject(lam=(-120.0, 2 * 120.0 * 2.9, -300.0), phi=((0, 1), (0, 0.3)), gamma=(0.5, 0.2))
    ] * 3
    rising = [Subject(lam=(5.0, 40.0, 50.0), phi=((0, 1), (0, 0.3)), gamma=(0.5, 0.2))] * 3
    for people in (beyond, rising):  # θ* = 2.9, beyond the safe range; a convex rising map
        for noise in (0.0, 15.0):
            patient = GreyBoxPatient([dataclasses.replace(p, sigma=noise) for p in people], 1)
            traj = run_batch(patient, BayesQuadraticPersonalizer, DEFAULT)
            assert np.all(traj.theta_hat[-1] > 2.3)  # the estimate goes to the upper bound
            # the edge of the safe range is not the optimum, the argmax may lie beyond it:
            # measured, the sd never falls below 0.32 (θ* = 2.9) and 0.41 (rising)
            assert np.min(traj.uncertainty) > 0.2
            e = verdict.evidence(
                traj.theta_hat, traj.uncertainty, traj.theta, traj.score, probe_amplitude=0.02
            )
            assert np.all(e.verdict[-1] == verdict.VERDICTS.index("not-found"))


def test_a_jump_of_the_optimum_is_found_again_and_a_stationary_patient_does_not_pay():
    detecting, ignoring = sessions("jump"), sessions("jump", NO_CHANGE_DETECTION)
    # measured: 36.7 % against 6.7 % within ±0.1 at the end; 2-sd coverage 55 % against 22 %
    assert within(detecting) > within(ignoring) + 0.2
    assert coverage(detecting) > coverage(ignoring) + 0.15
    plain, unguarded = sessions("stationary"), sessions("stationary", NO_CHANGE_DETECTION)
    # measured: 90.0 % and 90.0 % within, settled by reach 36 and 31.5
    assert within(plain) >= within(unguarded) - 0.02
    assert settle_reach(plain) <= settle_reach(unguarded) + 6


def test_an_exploration_floor_keeps_a_settled_session_looking():
    floor = dataclasses.replace(DEFAULT, explore_floor=0.055, explore_scale=1.9)
    looking, settled = sessions("stationary", floor), sessions("stationary")
    # the θ applied over reaches 100–150 spans a measured 0.33 in the tenth of the sessions that
    # look least, 0.22 without the floor (the targets' spread had shrunk with the sd)
    assert np.percentile(np.ptp(looking.theta[100:], axis=0), 10) > 0.3
    assert np.percentile(np.ptp(settled.theta[100:], axis=0), 10) < 0.25
    # what that buys where the quadratic is wrong: measured 54.2 % against 49.2 % of the
    # asymmetric maps' optima; stationary 91.7 % against 90.0 %
    assert within(sessions("asymmetric", floor)) > within(sessions("asymmetric")) + 0.03
    assert within(looking) >= within(settled)


def test_the_default_probes_wider_once_settled_and_finds_the_optima_closer():
    algorithm, wide = registry.TUNINGS[registry.DEFAULT]
    assert wide.wide_probe > 0
    narrow = dataclasses.replace(wide, wide_probe=0.0)
    patients = SCENARIOS["stationary"].patient(TUNING, people=40, seeds=3)
    probing = run_batch(patients, algorithm, wide, 150)
    patients = SCENARIOS["stationary"].patient(TUNING, people=40, seeds=3)
    floor = run_batch(patients, algorithm, narrow, 150)
    # the first wide target is drawn after reach 31: until then the sessions are the same (a
    # warm start stays near its accepted θ as before)
    np.testing.assert_array_equal(probing.theta[:32], floor.theta[:32])
    # measured over reaches 100–150: θ a root mean square 0.19 from θ̂ in the tenth of the
    # sessions that probe least, 0.09 on the floor alone
    off = np.sqrt(np.mean((probing.theta[100:] - probing.theta_hat[99:-1]) ** 2, axis=0))
    off_floor = np.sqrt(np.mean((floor.theta[100:] - floor.theta_hat[99:-1]) ** 2, axis=0))
    assert np.percentile(off, 10) > 0.17
    assert np.percentile(off_floor, 10) < 0.12
    # what that buys: measured |θ̂ − θ*| a mean 0.033 against 0.036, 95.0 % within ±0.1
    # against 94.2 %
    error = np.abs(probing.theta_hat[-1] - probing.theta_star[-1])
    error_floor = np.abs(floor.theta_hat[-1] - floor.theta_star[-1])
    assert np.mean(error) < 0.95 * np.mean(error_floor)
    assert within(probing) >= within(floor)


def test_a_patient_who_pays_for_a_change_of_theta_is_not_sent_as_wide():
    from personalizer import create
    from personalizer.kinematic import Arm, KinematicPatient
    from personalizer.simulate import scored_reach

    wide = registry.TUNINGS[registry.DEFAULT][1].wide_probe
    sent = []
    for seed in (0, 1):
        p, person = create(), KinematicPatient(Arm(), seed=seed)
        for reach in range(1, 151):
            p.update(scored_reach(person, p.theta))
            if reach >= 31 and (reach - 1) % 10 == 0:  # a target is drawn
                sent.append(abs(p.changing_state["target"] - p.last.theta_hat) >= wide - 1e-9)
    # measured: 20 of the 24 targets at least w from θ̂ (every one without the change-cost
    # gate); on grey-box patients 23–24 of 24
    assert np.mean(sent) <= 0.9


def test_a_slow_learner_is_followed_by_the_slow_candidates():
    for scenario, margin in (("slow-10", 0.1), ("slow-30", 0.2)):
        six, three = sessions(scenario), sessions(scenario, ISSUE_8_CANDIDATES)
        # measured: slow-10 80.8 % against 35.0 %, slow-30 63.3 % against 22.5 % within;
        # coverage 94 % and 92 %
        assert within(six) > within(three) + margin
        assert coverage(six) >= 0.9


def test_the_stationary_uncertainty_is_honest():
    traj = sessions("stationary")
    assert 0.9 <= coverage(traj) <= 0.98  # measured: 95.8 %
    assert np.all(traj.uncertainty > 0)
    assert np.all((traj.theta >= 0.8) & (traj.theta <= 2.4))
    assert np.max(np.abs(np.diff(traj.theta, axis=0))) <= 0.1 + 1e-12


def test_the_scalar_path_runs_the_same_model_on_a_warm_start():
    prior = Prior(1.7, 0.05)
    person = population(1, seed=4)[0]
    batch = run_batch(
        GreyBoxPatient([person], seed=2), BayesQuadraticPersonalizer, DEFAULT, priors=[prior]
    )
    p, patient = BayesQuadraticPersonalizer(prior=prior), GreyBoxPatient(person, seed=2)
    thetas = []
    for _ in range(150):
        thetas.append(p.theta)
        p.update(patient.reach(p.theta))
    np.testing.assert_array_equal(batch.theta[:, 0], thetas)
