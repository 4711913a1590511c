"""``paper-as-run``: the study's controller, checked against its equations written out plainly."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy import signal

from personalizer import PaperAsRunPersonalizer, PaperAsRunSettings, create, from_state
from personalizer import paper_as_run as as_run
from tests.personalizer.sessions import plain_band_pass, plain_observer_matrices, plain_session


def _follow(p: PaperAsRunPersonalizer, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    thetas, gradients = [], []
    for score in scores:
        thetas.append(p.theta)
        p.update(float(score))
        gradients.append(p.last.gradient)
    return np.array(thetas), np.array(gradients)


def test_the_filter_is_the_bilinear_band_pass_of_the_study():
    band_pass = as_run.band_pass(PaperAsRunSettings())
    assert_allclose(band_pass.b, [0.07825, 0.0, -0.07825], atol=5e-6)
    assert_allclose(band_pass.a, [1.0, -0.97439, 0.84351], atol=5e-6)
    b, a = plain_band_pass()
    assert_allclose(band_pass.b, b, rtol=1e-12)
    assert_allclose(band_pass.a, a, rtol=1e-12)


def test_the_filter_starts_at_zero_and_the_observer_reads_it_a_reach_late():
    p = create("paper-as-run")
    filtered = []
    for _ in range(6):
        p.update(-100.0)  # a constant cost of 100: a filter started at rest would pass 0
        filtered.append(-p.last.filtered_score)
    b, a = plain_band_pass()
    expected = signal.lfilter(b, a, np.full(5, 100.0))  # zero initial registers
    assert filtered[0] == 0.0
    assert_allclose(filtered[1:], expected, rtol=1e-12)
    assert filtered[1] == pytest.approx(7.825, abs=1e-3)  # the first cost enters as a step


def test_without_the_delay_the_observer_reads_the_same_reach():
    p = create("paper-as-run", filter_delay=0)
    p.update(-100.0)
    assert -p.last.filtered_score == pytest.approx(plain_band_pass()[0][0] * 100, rel=1e-12)


def test_the_observer_gain_is_the_dead_beat_gain_to_four_decimals():
    r, psi = plain_observer_matrices()
    observability = np.vstack([psi @ np.linalg.matrix_power(r, n) for n in range(5)])
    ackermann = np.linalg.matrix_power(r, 5) @ np.linalg.solve(observability, np.eye(5)[:, 4])
    assert_allclose(PaperAsRunSettings().observer_gain, ackermann, atol=5e-5)
    assert np.abs(np.linalg.eigvals(r - np.outer(ackermann, psi))).max() < 1e-3


def test_the_observer_forgets_its_state_after_five_updates():
    settings = PaperAsRunSettings()
    rng = np.random.default_rng(1)
    z = rng.normal(0, 10, size=(2, 5))  # two observers, two different states
    first_difference = np.abs(z[0] - z[1]).max()
    differences = []
    for u in rng.normal(0, 1, size=6):  # the same inputs into both
        z = as_run.observe(settings, z, np.full(2, u))
        differences.append(np.abs(z[0] - z[1]).max() / first_difference)
    assert differences[3] > 0.1  # four updates are not enough
    assert differences[4] < 1e-3 and differences[5] < 1e-3  # five are (to L's rounding)


@pytest.mark.parametrize(("delay", "integrated"), [(True, True), (False, True), (True, False)])
def test_a_session_of_the_plain_equations_is_reproduced(delay, integrated):
    thetas, scores, gradients = plain_session(delay=delay, integrated=integrated)
    assert thetas[-1] - thetas[0] > 0.5  # the session moves θ: the check is not trivial
    p = create("paper-as-run", filter_delay=int(delay), integrated_dither=integrated)
    mine, my_gradients = _follow(p, scores)
    assert_allclose(mine, thetas, rtol=0, atol=1e-9)
    assert_allclose(my_gradients, -gradients, rtol=1e-9, atol=1e-9)  # reported as d score/dθ


def test_theta_is_clamped_while_the_optimizer_state_winds_up():
    thetas, scores, _ = plain_session(reaches=200, theta_star=0.3)  # below the range
    p = create("paper-as-run")
    mine, _ = _follow(p, scores)
    assert_allclose(mine, thetas, rtol=0, atol=1e-9)
    assert mine.min() == 0.8 and mine.max() <= 2.6
    assert p.changing_state["theta_bar"] < 0.7  # no anti-windup, as in the study
    assert p.theta_hat == 0.8


def test_the_integrated_dither_oscillates_by_1_307_a_about_theta_hat():
    p = create("paper-as-run", optimizer_gain=0.0)  # the dither alone
    thetas, _ = _follow(p, np.full(40, -20.0))
    period, reaches = thetas[-8:], np.arange(33, 41)  # the last dither period
    # θ_r = A·sin(ω_o r + φ) has 2·mean(θ_r e^{−iω_o r}) = A·e^{i(φ − π/2)}
    harmonic = 2j * np.mean(period * np.exp(-1j * math.pi / 4 * reaches))
    assert abs(harmonic) == pytest.approx(1.307 * 0.06, rel=1e-3)
    # θ of reach r lags sin(ω_o r), the demodulation reference of reach r, by 112.5°
    lag = -math.degrees(np.angle(harmonic))
    assert lag == pytest.approx(112.5, abs=0.1)
    assert p.theta_hat == pytest.approx(period.mean(), abs=1e-9)


def test_a_session_resumes_from_its_state_bit_identically():
    _, scores, _ = plain_session()
    whole = create("paper-as-run")
    first, _ = _follow(whole, scores)
    part = create("paper-as-run")
    _follow(part, scores[:37])
    resumed = from_state(json.loads(json.dumps(part.state)))
    rest, _ = _follow(resumed, scores[37:])
    assert list(rest) == list(first[37:])


@settings(max_examples=100, deadline=None)
@given(scores=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=80))
def test_theta_stays_in_its_range_whatever_the_scores(scores):
    p = create("paper-as-run", theta_max=2.4)  # a clinic's narrower range
    for score in scores:
        theta = p.update(score)
        assert 0.8 <= theta <= 2.4 and theta == p.theta
        assert 0.8 <= p.theta_hat <= 2.4


def test_its_range_may_not_pass_the_hard_limits():
    with pytest.raises(ValueError, match="must lie within"):
        create("paper-as-run", theta_max=3.1)


@pytest.mark.parametrize(
    "setting",
    [
        {"omega_o": 4.0},
        {"omega_o": 1e308},
        {"observer_angle": 0.0},
        {"filter_centre": math.inf},
        {"filter_quality": 1e-300},
        {"dither_amplitude": 0.0},
        {"dither_amplitude": 1.0},
        {"newton_region": math.inf},
        {"optimizer_gain": math.nan},
        {"observer_gain": (1.0, 2.0, 3.0)},
        {"filter_delay": 2},
        {"integrated_dither": "no"},
    ],
)
def test_a_setting_it_cannot_run_with_is_refused(setting):
    with pytest.raises(ValueError):
        create("paper-as-run", **setting)
