"""The fitted preference map of the reports: exact on exact data, honest on noise.

Tolerances are derived from the noise, not tuned to pass. For n pairs (θ_i, J_i) with Gaussian
noise of known σ, the delta method gives the optimum's standard error from the design alone:
SE_σ = σ·√(gᵀ(XᵀX)⁻¹g), g = ∂θ*/∂λ at the true λ. An estimate more than 3 SE_σ off happens with
probability 0.27 % for a correct fit, so 3 SE_σ is the tolerance. A session adds one error that
is not noise: the score lags θ (motor adaptation), biasing a static fit toward where θ came
from. That bias is measured on the noise-free twin session (same person and personalizer,
σ = 0) and added to the tolerance.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, TUNINGS, GreyBoxPatient, create, registry, run, run_batch
from personalizer import preference_map as pm
from personalizer.benchmark.suite import sessions
from personalizer.scenarios import SCENARIOS, TUNING

A = SUBJECTS["A"]


def se_from_noise(theta: np.ndarray, lam, sigma: float) -> float:
    """SE of θ* from the design and the known σ (delta method at the true λ)."""
    x = np.column_stack([theta**2, theta, np.ones_like(theta)])
    g = np.array([lam[1] / (2 * lam[0] ** 2), -1 / (2 * lam[0]), 0.0])
    return float(sigma * np.sqrt(g @ np.linalg.inv(x.T @ x) @ g))


def test_exact_quadratic_is_recovered_exactly():
    theta = np.random.default_rng(0).permutation(np.linspace(0.9, 2.3, 30))  # θ back and forth
    fitted = pm.fit(theta, A.preference(theta))
    assert_allclose(fitted.lam, A.lam, rtol=1e-9)
    assert_allclose(fitted.theta_star, A.theta_star, rtol=1e-12)
    assert_allclose(fitted.value(theta), A.preference(theta), atol=1e-9)
    assert fitted.theta_range == (0.9, 2.3) and fitted.reaches == 30


def test_a_sweep_cannot_tell_the_lag_and_its_interval_holds_both_optima():
    # θ rising in equal steps: a parabola in θ_i is one in θ_{i-1} too, so the same exact
    # scores fit lag 0 (θ* = 1.673) and lag 1 (θ* one step lower) alike
    theta = np.linspace(0.9, 2.3, 30)
    fitted = pm.fit(theta, A.preference(theta))
    assert_allclose(fitted.lam, A.lam, rtol=1e-9)  # the map drawn: the pairs as recorded
    assert fitted.optimum.lag_weight == pytest.approx(0.5)
    low, high = fitted.theta_star_interval
    step = theta[1] - theta[0]
    assert low < A.theta_star - step < A.theta_star < high < A.theta_star + step


def test_data_that_cannot_fix_a_parabola_gives_no_fit():
    assert pm.fit([1.0, 1.1, 1.2], [90.0, 95.0, 93.0]) is None  # fewer than 4 pairs
    assert pm.fit([1.0, 1.2, 1.0, 1.2, 1.0], [90.0, 95.0, 91.0, 96.0, 89.0]) is None  # 2 θ values
    assert pm.fit([], []) is None
    with pytest.raises(ValueError):
        pm.fit([1.0, 1.1, 1.2, 1.3], [90.0, np.nan, 93.0, 94.0])
    with pytest.raises(ValueError):
        pm.fit([1.0, 1.1], [90.0])


def test_a_convex_fit_has_no_optimum():
    theta = np.linspace(1.0, 2.0, 20)
    fitted = pm.fit(theta, 50 * (theta - 1.5) ** 2 + 100)
    assert fitted.lam[0] > 0
    assert fitted.theta_star is None and fitted.theta_star_interval is None


def test_band_and_interval_are_calibrated_on_a_static_map():
    # No adaptation: the only error is the Gaussian noise the delta method assumes, so the
    # 95 % intervals must cover the truth 95 % of the time (±3 binomial SDs over 400 fits).
    rng = np.random.default_rng(7)
    theta = np.repeat(np.linspace(1.0, 2.2, 25), 6)
    covered_star, covered_band = [], []
    for _ in range(400):
        fitted = pm.fit(theta, A.preference(theta) + A.sigma * rng.standard_normal(theta.size))
        low, high = fitted.theta_star_interval
        covered_star.append(low <= A.theta_star <= high)
        band_low, band_high = fitted.band(1.3)
        covered_band.append(band_low[0] <= A.preference(1.3) <= band_high[0])
    binomial = 3 * np.sqrt(0.95 * 0.05 / 400)
    assert abs(np.mean(covered_star) - 0.95) < binomial
    assert abs(np.mean(covered_band) - 0.95) < binomial
    # and the reported SE is the SE the noise implies
    assert_allclose(fitted.theta_star_se, se_from_noise(theta, A.lam, A.sigma), rtol=0.25)


def adaptation_bias(iterations: int) -> float:
    """|θ̂* − θ*| of subject A's noise-free session: the lag's bias, no noise in it."""
    twin = run(GreyBoxPatient(A, seed=0, noise_scale=0), create(), iterations)
    return abs(pm.fit(twin.theta, twin.score).theta_star - A.theta_star)


def test_recovers_the_optimum_of_a_simulated_session_within_its_noise():
    # Subject A at the paper's noise (σ = 16.8), the paper's 150 reaches, the default
    # personalizer. Seed 3 is a session whose θ travelled from 1.0 past θ* (the map needs that
    # spread, see the next test). One session is held to the 3-SE tolerance (a miss 1 in 370
    # for a correct fit); its 95 % interval misses 1 session in 20 by design, so the interval
    # is held to its level over 100 sessions below.
    session = run(GreyBoxPatient(A, seed=3), create(), 150)
    fitted = pm.fit(session.theta, session.score)
    bias = adaptation_bias(150)
    tolerance = 3 * se_from_noise(session.theta, A.lam, A.sigma) + bias
    assert bias < 0.05 and tolerance < 0.15  # a tolerance that says something
    assert abs(fitted.theta_star - A.theta_star) < tolerance


def test_most_simulated_sessions_are_within_that_tolerance():
    # Over 100 seeded sessions the noise budget must hold at least 90 % of the time (we measure
    # 96 %); the misses are sessions whose θ barely moved, where the fitted curvature is noise.
    algorithm, settings = TUNINGS["grey-box"]
    sessions = run_batch(GreyBoxPatient([A] * 100, seed=11), algorithm, settings, 150)
    bias = adaptation_bias(150)
    within = []
    for k in range(100):
        theta = sessions.theta[:, k]
        star = pm.fit(theta, sessions.score[:, k]).theta_star
        tolerance = 3 * se_from_noise(theta, A.lam, A.sigma) + bias
        within.append(star is not None and abs(star - A.theta_star) < tolerance)
    assert np.mean(within) >= 0.9


def coverage(theta: np.ndarray, score: np.ndarray, star: np.ndarray) -> tuple[float, float]:
    """Share of sessions (columns) whose 95 % interval covers θ* (none: not covered), and the
    intervals' median width."""
    intervals = [pm.fit(theta[:, k], score[:, k]).theta_star_interval for k in range(len(star))]
    covered = [i is not None and i[0] <= s <= i[1] for i, s in zip(intervals, star, strict=True)]
    return float(np.mean(covered)), float(np.median([i[1] - i[0] for i in intervals if i]))


@pytest.mark.parametrize("name", [registry.DEFAULT, "bayes-quadratic", "bayes-local"])
def test_the_interval_covers_the_optimum_of_simulated_sessions_at_its_level(name):
    # 100 sessions of subject A (lag 1, the paper's noise): measured 94 % (the default,
    # bayes-learning-fit), 97 % (bayes-quadratic) and 98 % (bayes-local), median widths 0.132,
    # 0.152 and 0.147. The fit against the same reach's θ with the textbook interval covered
    # 78 % (bayes-quadratic) and 88 % (bayes-local).
    traj = sessions(GreyBoxPatient([A] * 100, seed=11), name, 150)
    covered, width = coverage(traj.theta, traj.score, np.full(100, A.theta_star))
    assert covered >= 0.9 and width < 0.2  # covering by being wide is no cover


def test_the_interval_of_realistic_sessions_is_widened_by_their_shape_and_learning():
    # 40 realistic people (bathtub maps, noise that grows with the cost, learning; tuning
    # population) with bayes-local: measured 72.5 % covered (of all 40, an undetermined
    # interval counted as a miss; the textbook interval: 10 % on the held-out population),
    # median width 0.168. Below 95 %: both shape checks share some of the parabola's pull
    # toward the shallower wall (docs/measurements.md)
    patient = SCENARIOS["realistic"].patient(TUNING, people=40, seeds=1)
    star = patient.theta_star.copy()
    traj = sessions(patient, "bayes-local", 150, None, SCENARIOS["realistic"].theta_range)
    covered, width = coverage(traj.theta, traj.score, star)
    assert covered >= 0.7 and width < 0.3
