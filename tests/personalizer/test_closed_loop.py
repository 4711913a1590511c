"""The paper's simulation claims (section IV-E), checked on subjects A and B.

The paper: with one tuning for everybody the grey-box algorithm finds θ* for both A and B,
and the black-box ES (same a, ω_o; k = 0.005) fails on B. Each test names the claim and
asserts what our implementation measures (see README, "What the paper's claims came to").
"""

import numpy as np
import pytest

from personalizer import PAPER, SUBJECTS, TUNINGS, GreyBoxPatient, run_batch

SEEDS = 40


def final_errors(subject: str, personalizer: str, noise_scale: float, iterations=150):
    algorithm, settings = TUNINGS[personalizer]
    patient = GreyBoxPatient([SUBJECTS[subject]] * SEEDS, seed=2024, noise_scale=noise_scale)
    traj = run_batch(patient, algorithm, settings, iterations)
    return np.abs(traj.theta_hat[-1] - SUBJECTS[subject].theta_star), traj


@pytest.mark.parametrize("subject", ["A", "B"])
def test_claim_met_noise_free_default_grey_box_finds_theta_star_for_both(subject):
    errors, _ = final_errors(subject, "grey-box", noise_scale=0)
    assert errors.max() < 0.1


@pytest.mark.parametrize("subject", ["A", "B"])
def test_printed_tuning_does_not_converge_its_gradient_branch_jumps_bound_to_bound(subject):
    errors, traj = final_errors(subject, "paper", noise_scale=0)
    assert errors.min() > 0.3
    assert np.abs(np.diff(traj.theta, axis=0)).max() > 1.0  # θ steps of more than 1 θ unit


def test_claim_met_noise_free_black_box_fails_on_b_but_not_on_a():
    errors_b, traj_b = final_errors("B", "black-box", noise_scale=0, iterations=600)
    assert errors_b.min() > 0.5 and traj_b.theta_hat[-1].max() < 1.1  # stuck far below θ*
    errors_a, _ = final_errors("A", "black-box", noise_scale=0, iterations=600)
    assert errors_a.max() < 0.1  # on A it gets there, slowly (~300 reaches)


@pytest.mark.parametrize("subject", ["A", "B"])
def test_claim_not_met_at_the_papers_own_noise_within_150_reaches(subject):
    # σ = 16.8 (A), 22.4 (B) against a dither signal of a·|u'| ≈ 4 score points: most
    # sessions end outside ±0.1 of θ*. If this starts failing, the algorithm got better:
    # update the README's table and this test together.
    errors, _ = final_errors(subject, "grey-box", noise_scale=1.0)
    assert np.mean(errors < 0.1) < 0.5


def test_grey_box_tuning_is_not_the_printed_one():
    _, settings = TUNINGS["grey-box"]
    assert settings != PAPER and TUNINGS["paper"][1] == PAPER
