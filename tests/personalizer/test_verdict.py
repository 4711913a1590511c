"""The session verdict's rules, and its precision on fixed seeds."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from personalizer import preference_map, registry, verdict
from personalizer.benchmark import run_suite, scenario_group
from personalizer.scenarios import HELD_OUT

PROBE = 0.02


def session(theta_hats, sds, applied=None, scores=None):
    """A session as lists; by default θ applied around θ̂ on a concave map peaking at 1.6."""
    n = len(theta_hats)
    applied = list(np.linspace(1.0, 1.9, n)) if applied is None else applied
    scores = [150 - 100 * (t - 1.6) ** 2 for t in applied] if scores is None else scores
    return verdict.assess(theta_hats, sds, applied, scores, probe_amplitude=PROBE)


def test_converged_when_settled_and_the_interval_is_narrow():
    result = session([1.6] * 30, [0.04] * 30)
    assert result.verdict == "converged" and result.spread == 0.0
    assert result.lower == pytest.approx(1.6 - 1.96 * 0.04, abs=1e-3)
    assert result.applied_range == (1.0, 1.9)


def test_not_found_on_a_bound_even_when_settled_and_confident():
    result = session([2.4 - PROBE] * 30, [0.01] * 30, applied=[2.4] * 30)
    assert result.verdict == "not-found" and "safe limit 2.40" in result.reason
    low = session([0.8] * 30, [0.01] * 30, applied=[0.8] * 30)
    assert low.verdict == "not-found" and "safe limit 0.80" in low.reason


def test_not_found_outside_the_synergies_the_patient_used():
    applied = list(np.linspace(1.0, 1.8, 30))  # the highest θ tried is 1.8
    result = session([2.0] * 30, [0.01] * 30, applied=applied)
    assert result.verdict == "not-found" and "outside the synergies" in result.reason
    peaked = [150 - 100 * (t - 1.81) ** 2 for t in applied]  # the scores agree with θ̂
    inside = session([1.8 + PROBE / 2] * 30, [0.01] * 30, applied=applied, scores=peaked)
    assert inside.verdict == "converged"  # within the probe amplitude of what was tried


def test_not_found_when_the_scores_show_no_interior_optimum():
    applied = list(np.linspace(1.0, 1.9, 30))
    convex = [100 + 80 * (t - 1.45) ** 2 for t in applied]
    result = session([1.5] * 30, [0.01] * 30, applied=applied, scores=convex)
    assert result.verdict == "not-found" and "no best θ" in result.reason


def test_the_convexity_is_that_of_the_preference_map_fit_and_only_beyond_its_noise():
    rng = np.random.default_rng(3)
    applied = 1.6 + rng.uniform(-0.15, 0.15, 60)  # a session kept near a known θ
    scores = 140 - 20 * (applied - 1.6) ** 2 + rng.normal(0, 18, 60)
    z = verdict._convexity_z(verdict._running_sums(applied[:, None], scores[:, None]))[:, 0]
    for end in (5, 20, 60):
        fitted = preference_map.fit(applied[:end], scores[:end])
        assert z[end - 1] == pytest.approx(fitted.curvature_z, rel=1e-6)
    noisy = [(k, pm) for k in range(10, 61) if (pm := preference_map.fit(applied[:k], scores[:k]))]
    assert any(pm.lam[0] > 0 for _, pm in noisy)  # convex by noise somewhere ...
    result = session([1.6] * 60, [0.02] * 60, applied=list(applied), scores=list(scores))
    assert result.verdict == "converged"  # ... which does not make it not-found


@pytest.mark.parametrize(
    ("theta_hats", "sds", "reason"),
    [
        ([1.6] * 10, [0.01] * 10, "10 scored reaches; at least 15 are needed"),
        (list(np.linspace(1.4, 1.6, 30)), [0.01] * 30, "the estimate moved by"),
        ([1.6] * 30, [None] * 30, "reports no uncertainty"),
        ([1.6] * 30, [0.08] * 30, "the 95 % interval is ±0.157"),
    ],
)
def test_not_converged_says_why(theta_hats, sds, reason):
    result = session(theta_hats, sds)
    assert result.verdict == "not-converged" and reason in result.reason


def test_no_reaches_is_not_converged_and_mismatched_lengths_are_refused():
    assert verdict.assess([], [], [], [], probe_amplitude=PROBE).verdict == "not-converged"
    with pytest.raises(ValueError):
        verdict.assess([1.6], [], [1.6], [100.0], probe_amplitude=PROBE)


def test_the_batch_rules_agree_with_one_session_at_a_time():
    rng = np.random.default_rng(5)
    reaches, n = 40, 30
    theta_hat = 1.6 + np.cumsum(rng.normal(0, 0.01, (reaches, n)), axis=0)
    sd = rng.uniform(0.01, 0.08, (reaches, n))
    applied = np.clip(theta_hat + rng.normal(0, 0.05, (reaches, n)), 0.8, 2.4)
    scores = 150 - rng.uniform(-50, 150, n) * (applied - 1.6) ** 2 + rng.normal(0, 5, (reaches, n))
    e = verdict.evidence(theta_hat, sd, applied, scores, probe_amplitude=PROBE)
    for k in range(n):
        for end in (10, 25, 33, 40):
            one = verdict.assess(
                list(theta_hat[:end, k]),
                list(sd[:end, k]),
                list(applied[:end, k]),
                list(scores[:end, k]),
                probe_amplitude=PROBE,
            )
            assert one.verdict == verdict.VERDICTS[e.verdict[end - 1, k]]
    assert len(set(e.verdict[-1])) == 3  # the rules were each exercised


def test_evidence_read_under_another_rule_is_that_rules_own():
    rng = np.random.default_rng(8)
    theta_hat = 1.6 + np.cumsum(rng.normal(0, 0.01, (60, 40)), axis=0)
    sd = rng.uniform(0.01, 0.1, (60, 40))
    applied = np.clip(theta_hat + rng.normal(0, 0.05, (60, 40)), 0.8, 2.4)
    scores = 150 - 80 * (applied - 1.6) ** 2 + rng.normal(0, 5, (60, 40))
    e = verdict.evidence(theta_hat, sd, applied, scores, probe_amplitude=PROBE)
    for rule in (verdict.Rule(25, 0.03, 0.08), verdict.Rule(40, 0.08, 0.2)):
        own = verdict.evidence(theta_hat, sd, applied, scores, probe_amplitude=PROBE, rule=rule)
        read = verdict.under(e, rule)
        assert_array_equal(read.spread, own.spread)
        assert_array_equal(read.verdict, own.verdict)
        assert not np.array_equal(read.verdict, e.verdict)  # the rule changed something


def test_stop_now_after_confirm_converged_verdicts_in_a_row():
    hats, sds = [1.6] * 40, [0.04] * 40
    applied = [1.5, 1.6, 1.7, 1.65] * 10
    scores = [150 - 100 * (t - 1.6) ** 2 for t in applied]
    first = verdict.DEFAULT.window + verdict.DEFAULT.confirm - 1
    stops = [
        verdict.stop_now(hats[:k], sds[:k], applied[:k], scores[:k], probe_amplitude=PROBE)
        for k in range(1, 41)
    ]
    assert_array_equal(np.flatnonzero(stops) + 1, np.arange(first, 41))
    wide = [0.04] * 39 + [0.2]  # the last verdict is unsure again: keep going
    assert not verdict.stop_now(hats, wide, applied, scores, probe_amplitude=PROBE)


def test_precision_of_converged_on_a_fixed_held_out_population():
    # The clinical bar: of the sessions whose verdict is converged, at least 95 % end within ±0.1.
    # The held-out population (100 people × 10 sessions, noise seed 0), own noise, with the
    # product's personalizer, whose sd the rule was tuned on.
    group = scenario_group("stationary", HELD_OUT, people=100, seeds=10, seed=0)
    (row, _hard) = run_suite([group], [registry.DEFAULT])
    assert row.converged > 0.3  # the verdict is reached, not only never wrong
    assert row.precision >= 0.95


def test_a_session_does_not_stop_confident_at_its_own_bound() -> None:
    """θ̂ settled at 1.81 with a narrow interval: confident on the default range 0.8-2.4, but
    at the bound of a session kept to 1.8-2.4, where the best θ may lie beyond."""
    applied = [1.8 + 0.03 * (1 + np.sin(k)) for k in range(30)]
    scores = [100 - 50 * (t - 1.81) ** 2 for t in applied]
    rows = ([1.81] * 30, [0.01] * 30, applied, scores)
    assert verdict.stop_now(*rows, probe_amplitude=0.02)
    assert not verdict.stop_now(*rows, probe_amplitude=0.02, theta_min=1.8, theta_max=2.4)


def _probing_batch(optimum, seed=4, n=40, reaches=60):
    """Sessions whose estimate sits at 1.6 with a narrow interval, probing θ ± 0.15 around it,
    scored on a sharp map whose optimum after each reach is `optimum(reach)`."""
    rng = np.random.default_rng(seed)
    theta_hat = np.full((reaches, n), 1.6) + rng.normal(0, 0.002, (reaches, n))
    applied = theta_hat + rng.uniform(-0.15, 0.15, (reaches, n))
    peak = np.array([optimum(r) for r in range(reaches)])[:, None]
    scores = 150 - 100 * (applied - peak) ** 2 + rng.normal(0, 2, (reaches, n))
    return theta_hat, np.full((reaches, n), 0.03), applied, scores


@pytest.mark.parametrize(
    "optimum",
    [lambda r: 1.6 + 0.3 * (r >= 30), lambda r: 1.6 + 0.3 * r / 59],
    ids=["jump", "drift"],
)
def test_a_session_whose_recent_reaches_contradict_its_estimate_is_not_converged(optimum):
    rows = _probing_batch(optimum)
    e = verdict.evidence(*rows, probe_amplitude=PROBE)
    assert (e.verdict[-1] == 0).all()  # the last 30 reaches rise plainly away from θ̂
    assert (e.recent_z[-1] > verdict.DEFAULT.recent_z).all()
    unchecked = verdict.under(e, verdict.Rule(recent_z=np.inf))
    assert (unchecked.verdict[-1] == 1).all()  # settled and sure: only the check refuses it
    one = verdict.assess(*(list(column[:, 0]) for column in rows), probe_amplitude=PROBE)
    assert one.verdict == "not-converged" and "still rise away from the estimate" in one.reason


def test_a_stationary_session_still_converges_under_the_recent_check():
    e = verdict.evidence(*_probing_batch(lambda r: 1.6), probe_amplitude=PROBE)
    assert np.mean(e.verdict[-1] == 1) >= 0.9
    assert np.nanmax(e.recent_z[-1]) < 4


def test_the_recent_check_is_the_slope_at_the_estimate_of_the_last_reaches_own_fit():
    rng = np.random.default_rng(6)
    applied = 1.5 + rng.uniform(-0.3, 0.3, 50)
    scores = 140 - 60 * (applied - 1.7) ** 2 + rng.normal(0, 3, 50)
    theta = np.full(50, 1.55)
    sums = verdict._running_sums(applied[:, None], scores[:, None])
    z = verdict._recent_slope_z(theta[:, None], sums)[:, 0]
    for end in (10, verdict.RECENT, 50):
        last = slice(max(0, end - verdict.RECENT), end)
        x, y = applied[last], scores[last]
        design = np.vander(x - 1.55, 3)  # (θ − θ̂)², θ − θ̂, 1: the slope at θ̂ is a coefficient
        coef, residual, *_ = np.linalg.lstsq(design, y, rcond=None)
        covariance = residual[0] / (len(x) - 3) * np.linalg.inv(design.T @ design)
        assert z[end - 1] == pytest.approx(abs(coef[1]) / np.sqrt(covariance[1, 1]), rel=1e-6)
