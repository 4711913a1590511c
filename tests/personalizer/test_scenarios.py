"""The scenario suite: each scenario is reproducible and changes what it says."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from personalizer import GreyBoxPatient, population
from personalizer.scenarios import HELD_OUT, SCENARIOS, TUNING

GRID = np.linspace(0.8, 2.4, 321)


def scores_at(patient, thetas):
    return np.array([patient.reach(theta) for theta in thetas])


def test_the_stationary_scenario_is_the_grey_box_population_with_its_noise():
    patient = SCENARIOS["stationary"].patient(HELD_OUT, people=8, seeds=2, noise_seed=3)
    people = [p for p in population(8, HELD_OUT) for _ in range(2)]
    thetas = np.linspace(1.0, 2.0, 30)[:, None] * np.ones(16)
    assert_allclose(
        scores_at(patient, thetas), scores_at(GreyBoxPatient(people, seed=3), thetas), atol=1e-9
    )


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_a_scenario_is_reproducible_from_its_seeds_and_differs_between_them(name):
    thetas = np.full((20, 12), 1.5)
    first, again, other = (
        scores_at(SCENARIOS[name].patient(seed, people=6, seeds=2), thetas)
        for seed in (TUNING, TUNING, HELD_OUT)
    )
    assert_array_equal(first, again)
    assert not np.allclose(first, other)


@pytest.mark.parametrize(
    ("name", "scale", "offset"), [("scale-0.1", 0.1, 0), ("scale-10", 10, 0), ("offset", 1, 500)]
)
def test_scaled_and_offset_scores_are_the_stationary_sessions_in_other_units(name, scale, offset):
    thetas = 1.0 + 0.01 * np.arange(40)[:, None] * np.ones(10)
    plain = scores_at(SCENARIOS["stationary"].patient(TUNING, people=5, seeds=2), thetas)
    changed = scores_at(SCENARIOS[name].patient(TUNING, people=5, seeds=2), thetas)
    assert_allclose(changed, scale * plain + offset, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["stationary", "skewed", "asymmetric", "flat-topped"])
def test_every_map_peaks_at_theta_star_and_falls_away_on_both_sides(name):
    patient = SCENARIOS[name].patient(TUNING, people=20, seeds=2)
    u = np.array([patient.preference(np.full(40, t)) for t in GRID])
    peak = GRID[np.argmax(u, axis=0)]
    assert np.abs(peak - patient.theta_star).max() <= GRID[1] - GRID[0]
    left = GRID[:, None] < patient.theta_star
    assert np.all(np.where(left[1:] & left[:-1], np.diff(u, axis=0) > 0, True))
    assert np.all(np.where(~left[1:] & ~left[:-1], np.diff(u, axis=0) < 0, True))


def test_theta_star_drifts_by_0_3_over_the_session_and_jumps_by_0_3_at_its_middle():
    for name in ("drift", "jump"):
        patient = SCENARIOS[name].patient(TUNING, people=10, seeds=1)
        start, stars = patient.theta_star, []
        for _ in range(150):
            stars.append(patient.theta_star)
            patient.reach(np.full(10, 1.5))
        stars = np.array(stars)
        assert_allclose(np.abs(stars[-1] - start), 0.3)
        assert np.all((stars[-1] - start) * (1.6 - start) > 0)  # towards the middle
        if name == "jump":
            assert_array_equal(stars[74], start)
            assert_array_equal(stars[75], stars[-1])


@pytest.mark.parametrize(
    ("name", "low", "high"), [("bound-low", 0.85, 0.95), ("bound-high", 2.25, 2.35)]
)
def test_theta_star_near_a_bound(name, low, high):
    stars = SCENARIOS[name].patient(TUNING, people=50, seeds=1).theta_star
    assert np.all((low <= stars) & (stars <= high))


@pytest.mark.parametrize(("name", "tau"), [("slow-10", (8, 12)), ("slow-30", (25, 35))])
def test_slow_adaptation_reaches_its_steady_state_with_the_stated_time_constant(name, tau):
    patient = SCENARIOS[name].patient(TUNING, people=30, seeds=1, noise_scale=0)
    before = scores_at(patient, np.full((1, 30), 1.2))[0]
    after = scores_at(patient, np.full((400, 30), 1.8))
    target = patient.preference(np.full(30, 1.8))
    assert_allclose(after[-1], target, rtol=1e-4)  # unity gain
    share = (after - before) / (target - before)  # first order: 1 − Γ0·… − e^(−k/τ)
    reaches_to_63 = np.argmax(share >= 1 - np.exp(-1), axis=0)
    assert np.all((tau[0] - 2 <= reaches_to_63) & (reaches_to_63 <= tau[1] + 1))


def test_failed_reaches_noise_and_session_length():
    thetas = np.full((150, 400), 1.5)
    plain = scores_at(SCENARIOS["stationary"].patient(TUNING, people=40, seeds=10), thetas)
    failed = scores_at(SCENARIOS["outliers"].patient(TUNING, people=40, seeds=10), thetas)
    assert 0.04 < np.mean(plain - failed > 40) < 0.06
    growing = scores_at(SCENARIOS["noise-growing"].patient(TUNING, people=40, seeds=10), thetas)
    ratio = np.std(np.diff(growing[-30:], axis=0)) / np.std(np.diff(growing[:30], axis=0))
    assert 2.15 < ratio < 2.55  # σ grows from ×1.2 to ×2.8 between the two windows: 2.34
    heavy = scores_at(SCENARIOS["heavy-tails"].patient(TUNING, people=40, seeds=10), thetas)
    kurtosis = [((x - x.mean()) ** 4).mean() / x.var() ** 2 for x in (plain, heavy)]
    assert kurtosis[0] < 3.5 < 5 < kurtosis[1]
    assert SCENARIOS["short"].iterations == 40 and SCENARIOS["stationary"].iterations == 150
