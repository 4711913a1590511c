"""The realistic scenario family: what real patients do, pinned on seeded populations."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from backend.cli import main
from personalizer import TUNINGS, realistic, registry, verdict
from personalizer.base import Prior
from personalizer.bayes_local import local_estimate
from personalizer.benchmark.suite import run_suite, scenario_groups, sessions
from personalizer.learning_fit import LearningFitSettings, learning_estimates
from personalizer.scenarios import FAMILIES, SCENARIOS, TUNING, WARM_PRIOR_SD
from personalizer.simulate import Batched


def patients(name: str = "realistic", people: int = 30, seeds: int = 1, noise_seed: int = 0):
    return SCENARIOS[name].patient(TUNING, people=people, seeds=seeds, noise_seed=noise_seed)


def learnt_scores(patient, theta: np.ndarray, reaches: int = 400) -> np.ndarray:
    """Scores at a fixed θ per session, after the learning (reaches, sessions)."""
    while patient.learning_factor(patient.reaches).max() > 1:
        patient.reach(theta)
    return np.array([patient.reach(theta) for _ in range(reaches)])


def test_the_family_is_four_scenarios_in_a_range_that_holds_every_optimum():
    assert FAMILIES["realistic"] == [
        "realistic",
        "realistic-60",
        "realistic-lag",
        "realistic-warm",
    ]
    patient = patients(people=200)
    low, high = SCENARIOS["realistic"].theta_range
    assert low <= 1.3 <= patient.theta_star.min() and patient.theta_star.max() <= 2.5 <= high
    assert patient.theta_star.max() > 2.4  # above the default range: the family's own range


def test_the_noise_grows_with_the_cost():
    patient = patients(people=10)
    star = patient.theta_star
    near = learnt_scores(patients(people=10), star)
    away = learnt_scores(patients(people=10, noise_seed=1), star - 0.5)
    ratio = away.std(axis=0) / near.std(axis=0)
    cost_ratio = patient.steady_cost(star - 0.5) / patient.steady_cost(star)
    power = np.array([p.noise_power for p in patient.subjects])
    assert np.all(ratio > 1.5)
    # sd ∝ J^α, measured from 400 reaches at each θ (sd's sampling error ≈ 4 %, skew widens it)
    assert_allclose(ratio, cost_ratio**power, rtol=0.25)


def test_the_noise_is_right_skewed_in_the_cost_and_shared_by_neighbouring_reaches():
    patient = patients(people=10)
    residual = -learnt_scores(patient, patient.theta_star, 2000)
    residual = residual - residual.mean(axis=0)
    assert np.all(stats.skew(residual, axis=0) > 0)
    lag_one = np.mean(residual[1:] * residual[:-1], axis=0) / residual.var(axis=0)
    shared = np.array([p.shared for p in patient.subjects])
    assert np.all(lag_one > 0)
    assert_allclose(lag_one, realistic.SHARED_NOISE_ARC * shared, atol=0.1)


def test_the_map_is_an_asymmetric_bathtub_steeper_below_its_optimum():
    patient = patients(people=50)
    star, noise = patient.theta_star, np.array([p.noise_at_best for p in patient.subjects])
    rise = {
        d: (patient.steady_cost(star + d) - patient.steady_cost(star)) / noise
        for d in (-0.3, 0.3, -0.1, 0.1)
    }
    asymmetry = np.array([p.asymmetry for p in patient.subjects])
    assert_allclose(rise[-0.3] / rise[0.3], asymmetry, rtol=1e-12)
    assert asymmetry.min() >= 1.2 and asymmetry.max() <= 4
    # a flat bottom: the rise at ±0.1 is the real people's 0.21–0.43 noise sds (the two
    # sides' mean), and steep walls: 6–20 sds at 0.6
    bottom = (rise[-0.1] + rise[0.1]) / 2
    assert_allclose(bottom, [p.bottom for p in patient.subjects], rtol=1e-12)
    assert bottom.min() >= 0.2 and bottom.max() <= 0.45
    assert np.percentile(bottom, 10) < 0.25 and np.percentile(bottom, 90) > 0.4
    wall = (patient.steady_cost(star - 0.6) + patient.steady_cost(star + 0.6)) / 2
    assert_allclose((wall - patient.steady_cost(star)) / noise, [p.wall for p in patient.subjects])


def test_the_patient_learns_the_cost_falls_by_the_learning_factor_at_an_unchanged_theta():
    patient = patients(people=1, seeds=400)
    person = patient.subjects[0]
    theta = np.full(400, person.theta_star + 0.2)
    first = -patient.reach(theta)
    for _ in range(int(person.learning_reaches)):
        patient.reach(theta)
    learnt = -np.array([patient.reach(theta) for _ in range(5)]).ravel()
    assert 3 <= person.learning <= 20
    assert_allclose(first.mean() / learnt.mean(), person.learning, rtol=0.15)
    factor = [patient.learning_factor(r)[0] for r in range(60)]
    assert factor[0] == person.learning and np.all(np.diff(factor) <= 0)
    assert factor[int(np.ceil(person.learning_reaches))] == 1


def test_the_lag_variant_scores_the_previous_reach_and_the_warm_variant_has_moved():
    now, lagged = patients(people=5), patients("realistic-lag", people=5)
    for theta in (1.0, 1.0, 1.8):
        score_now, score_lagged = now.reach(theta), lagged.reach(theta)
    # the same noise draws: the lagged patient scored θ = 1.0 on the reach made at 1.8
    assert np.all(score_lagged < score_now)
    warm = patients("realistic-warm", people=100)
    moved = np.abs(warm.theta_star - warm.accepted)
    inside = (warm.accepted > 0.8) & (warm.accepted < 2.4)
    assert np.all((moved[inside] >= 0.3) & (moved[inside] <= 0.6))
    # the benchmark starts every warm session there, the oracle's too
    priors = [Prior(float(t), WARM_PRIOR_SD) for t in warm.accepted]
    for name in ("bayes-learning", "oracle"):
        first = sessions(patients("realistic-warm", people=100), name, 1, priors).theta[0]
        assert_allclose(first, warm.accepted)


@pytest.mark.parametrize(
    ("better", "worse", "seeds", "margin"),
    [
        # the tuning population, 30 people × 2 sessions (at 30 × 3: 47 % against 87 %)
        ("bayes-learning", "bayes-quadratic", 2, 0.25),
        # 30 people × 3 sessions: 86.7 % against 93.3 %
        ("bayes-local", "bayes-learning", 3, 0.05),
        # 30 people × 2 sessions: 46.7 % against 85 %
        ("bayes-evidence", "bayes-quadratic", 2, 0.25),
        # 30 people × 2 sessions: 85 % against 95 %
        ("bayes-evidence-local", "bayes-evidence", 2, 0.08),
    ],
)
def test_each_learning_personalizer_finds_more_realistic_optima(better, worse, seeds, margin):
    rows = run_suite(
        scenario_groups(["realistic"], population_seed=TUNING, people=30, seeds=seeds),
        [worse, better],
    )
    # the family's first scenario, `realistic` itself (the rows hold all four)
    within = {r.personalizer: r.within for r in rows if r.subject.startswith("realistic (")}
    assert within[better] >= within[worse] + margin, within
    assert all(r.out_of_range == 0 and r.max_step <= 0.1 + 1e-12 for r in rows)


def test_benchmark_realistic_prints_the_family_for_every_registered_personalizer(capsys):
    small = ["--population", "3", "--population-seeds", "1", "--speed-subjects", "0"]
    assert main(["benchmark", "--scenarios", "realistic", *small]) == 0
    text = capsys.readouterr().out
    for name in FAMILIES["realistic"]:
        table = text.split(f"subject {name} (held-out 3×1, seed=2)\n")[1].split("\n\n")[0]
        assert {line.split()[0] for line in table.splitlines()[1:]} == {
            *TUNINGS,
            "oracle",
        }


@pytest.mark.parametrize(
    "name", ["bayes-local", "bayes-evidence", "bayes-evidence-local", "bayes-learning-fit"]
)
def test_the_estimate_shown_is_never_a_theta_the_patient_did_not_try(name):
    traj = sessions(patients(people=10, seeds=2), name, 150, None, (0.8, 2.6))
    probe = TUNINGS[name][1].dither_amplitude
    low = np.minimum.accumulate(traj.theta, axis=0) - probe
    high = np.maximum.accumulate(traj.theta, axis=0) + probe
    assert np.all((low - 1e-12 <= traj.theta_hat) & (traj.theta_hat <= high + 1e-12))


def test_the_learning_fit_reads_a_learner_as_one_map_scaled_and_a_still_patient_as_one_map():
    # noise-free: a concave map times a learning factor 1 + 7 e^(−i/8), plus an offset
    theta = 1.7 + 0.25 * np.sin(np.arange(90) / 3.0)[None]
    factor = 1 + 7 * np.exp(-np.arange(90) / 8.0)
    learner = 500 - factor * (20 + 80 * (theta - 1.73) ** 2)
    still = 500 - (20 + 80 * (theta - 1.73) ** 2)
    settings = LearningFitSettings()
    rng = np.random.default_rng(0)
    for scores, learns in ((learner, True), (still, False)):
        noisy = scores + 0.01 * rng.standard_normal(scores.shape)
        hat, sd, odds = learning_estimates(settings, np.array([1.7]), theta, noisy)
        assert abs(hat[0] - 1.73) < 2e-3 and sd[0] < 2e-3
        assert (odds[0] > 10) if learns else (odds[0] < 0), odds
    for scores in (80 * (theta - 1.73) ** 2, 30 * theta):  # convex; a slope without a peak
        hat, sd, _ = learning_estimates(settings, np.array([1.7]), theta, scores)
        assert np.isnan(hat[0]) and np.isnan(sd[0])


def test_the_learning_fit_finds_more_optima_in_60_reaches_and_keeps_a_still_patient(monkeypatch):
    # the tuning population, 30 people × 2 sessions: 85 % against 66.7 %; stationary 93.3 %
    # and settle 32 for both (`bayes-evidence-local` given the default's wide probes, so that
    # only the learner side differs)
    algorithm, settings = registry.TUNINGS["bayes-evidence-local"]
    wide = dataclasses.replace(
        settings, wide_probe=registry.TUNINGS[registry.DEFAULT][1].wide_probe
    )
    monkeypatch.setitem(registry.TUNINGS, "local-wide", (algorithm, wide))
    chosen = ["realistic-60", "stationary"]
    groups = scenario_groups(chosen, population_seed=TUNING, people=30, seeds=2)
    rows = run_suite(groups, ["bayes-evidence-local", "local-wide", "bayes-learning-fit"])
    by = {(r.subject.split()[0], r.personalizer): r for r in rows if "hard" not in r.subject}
    old, new = by["realistic-60", "bayes-evidence-local"], by["realistic-60", "bayes-learning-fit"]
    assert new.within >= old.within + 0.15, (old.within, new.within)
    old, new = by["stationary", "local-wide"], by["stationary", "bayes-learning-fit"]
    assert new.within >= old.within - 0.02 and new.settle_iteration <= old.settle_iteration + 2


def test_the_local_estimate_is_exact_on_a_quadratic_and_absent_without_a_maximum():
    theta = np.linspace(1.4, 2.0, 60)[None]
    settings = TUNINGS["bayes-local"][1]
    concave = 100 - 80 * (theta - 1.73) ** 2
    local, sd = local_estimate(settings, np.array([1.7]), theta, concave, settings.bandwidth)
    assert abs(local[0] - 1.73) < 1e-4 and sd[0] < 1e-4  # the ridge's shrinkage, no more
    for scores in (80 * (theta - 1.73) ** 2, 30 * theta):  # convex; a slope without a peak
        local, _ = local_estimate(settings, np.array([1.7]), theta, scores, settings.bandwidth)
        assert np.isnan(local[0])


@pytest.mark.parametrize(
    "name",
    [
        "bayes-quadratic",
        "bayes-learning",
        "bayes-local",
        "bayes-evidence",
        "bayes-evidence-local",
        "bayes-learning-fit",
    ],
)
def test_a_session_of_pure_noise_never_ends_converged(name):
    # 100 + N(0, 40²) whatever θ, 30 reaches, θ held at 2.0 on reaches 6-20: no optimum at all.
    # The 100 sessions (seed s: default_rng(s)'s draws) run as one batch of the batched step,
    # which a personalizer per session reproduces bit for bit (test_vectorised), 50x faster.
    algorithm, settings = TUNINGS[name]
    scores = [100 + 40 * np.random.default_rng(seed).standard_normal(30) for seed in range(100)]
    scores = np.array(scores).T  # (reach, session)
    state = algorithm.initial_state(settings, 100)
    rows = []
    for reach, score in enumerate(scores, start=1):
        if 6 <= reach <= 20:
            theta = np.full(100, 2.0)
            state = algorithm.measured_at(settings, state, theta)
        else:
            theta = algorithm.next_theta(settings, state)
        state, out = algorithm.step(settings, state, score)
        rows.append((out.theta_hat, out.uncertainty, theta, score))
    for seed, session in enumerate(np.array(rows).transpose(2, 1, 0)):  # (what, reach)
        result = verdict.assess(*session.tolist(), probe_amplitude=0.02)
        assert result.verdict != "converged", (seed, result)


class _InOtherUnits:
    """Copies of the same realistic patients side by side in one batch, the k-th copy's
    scores a_k·score + b_k."""

    def __init__(self, make, units) -> None:
        self.copies, self.units = [make() for _ in units], units
        self.subjects = [s for copy in self.copies for s in copy.subjects]
        self.theta_star = np.concatenate([copy.theta_star for copy in self.copies])

    def reach(self, theta):
        parts = np.split(theta, len(self.copies))
        scored = zip(self.copies, self.units, parts, strict=True)
        return np.concatenate([a * copy.reach(t) + b for copy, (a, b), t in scored])


@pytest.mark.parametrize(
    "name",
    [
        "bayes-learning",
        "bayes-local",
        "bayes-evidence",
        "bayes-evidence-local",
        "bayes-learning-fit",
    ],
)
def test_the_learning_personalizers_are_the_same_on_scores_in_other_units(name):
    units = ((1.0, 0.0), (0.1, 0.0), (10.0, 0.0), (1.0, 500.0))  # the first: as they are
    run = sessions(_InOtherUnits(lambda: patients(people=10, seeds=2), units), name, 150)
    theta, theta_hat = (np.split(a, len(units), axis=1) for a in (run.theta, run.theta_hat))
    for k in range(1, len(units)):
        assert np.max(np.abs(theta[k] - theta[0])) <= 1e-9, units[k]
        assert np.max(np.abs(theta_hat[k] - theta_hat[0])) <= 1e-9, units[k]


def _final_share(scenario: str, name: str = "bayes-evidence", reaches: int = 0) -> np.ndarray:
    """The learner's share p after `reaches` (0: all) of 30 tuning sessions of `scenario`."""
    patient = SCENARIOS[scenario].patient(TUNING, people=30, seeds=1)
    algorithm, settings = TUNINGS[name]
    low, high = SCENARIOS[scenario].theta_range
    settings = dataclasses.replace(settings, theta_min=low, theta_max=high)
    loop = Batched(algorithm, settings, 30)
    for _ in range(reaches or SCENARIOS[scenario].iterations):
        loop.update(patient.reach(loop.theta))
    return loop.state.learner_share


def test_the_evidence_gives_a_learner_to_the_learner_filter_and_a_stationary_patient_not():
    # tuning population, 30 people: p ends above 0.5 in all 30 realistic sessions, below it
    # in all 30 stationary ones
    assert np.mean(_final_share("realistic") > 0.5) >= 0.9
    assert np.mean(_final_share("stationary") < 0.5) >= 0.9


def test_the_learning_fits_evidence_gives_a_learner_over_by_reach_30():
    # tuning population, 30 people: p above 0.5 after 30 reaches in 27 of the 30 realistic
    # sessions (the filters' evidence alone: by reach 40), in 1 of the 30 stationary ones
    assert np.mean(_final_share("realistic", "bayes-learning-fit", 30) > 0.5) >= 0.8
    assert np.mean(_final_share("stationary", "bayes-learning-fit", 30) > 0.5) <= 0.1


def test_bayes_evidence_is_bayes_quadratic_on_a_patient_who_does_not_learn():
    # tuning population, 30 people × 2 sessions: within 95 % / 96.7 %, settle 32 / 32
    rows = run_suite(
        scenario_groups(["stationary", "short"], population_seed=TUNING, people=30, seeds=2),
        ["bayes-quadratic", "bayes-evidence"],
    )
    by = {(r.subject.split()[0], r.personalizer): r for r in rows if "hard" not in r.subject}
    for scenario in ("stationary", "short"):
        old, new = by[scenario, "bayes-quadratic"], by[scenario, "bayes-evidence"]
        assert new.within >= old.within - 0.02, (scenario, old.within, new.within)
        assert new.settle_iteration <= old.settle_iteration + 2, scenario
