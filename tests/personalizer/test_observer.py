"""The gradient/curvature observer and the optimizer's switching rule (paper IV-B, IV-C)."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import GreyBoxPatient, GreyBoxPersonalizer, GreyBoxSettings, Subject, run
from personalizer.greybox import optimizer_step

QUADRATIC = (-158.15, 529.18, -293.34)  # subject A's preference map
HELD = dataclasses.replace(GreyBoxSettings(), optimizer_gain=1e-300)  # θ̂ effectively frozen


ONE_REACH_LATE = Subject(lam=QUADRATIC, phi=((0, 0), (0, 0)), gamma=(1.0, 0.0))
"""A noise-free static map whose score shows θ one reach late (Φ = 0: a pure delay)."""


def observer_matrices(omega: float, gain: np.ndarray):
    rotation = [[math.cos(omega), math.sin(omega)], [-math.sin(omega), math.cos(omega)]]
    rotation2 = [
        [math.cos(2 * omega), math.sin(2 * omega)],
        [-math.sin(2 * omega), math.cos(2 * omega)],
    ]
    a = np.eye(5)
    a[1:3, 1:3], a[3:5, 3:5] = rotation, rotation2
    psi = np.array([1, 1, 0, 0, -0.25])
    return a - np.outer(gain, psi)


def test_observer_error_dynamics_are_stable_with_the_printed_gain():
    settings = GreyBoxSettings()
    moduli = np.abs(
        np.linalg.eigvals(observer_matrices(settings.omega_o, np.array(settings.observer_gain)))
    )
    assert_allclose(np.sort(moduli), [0, 0.926, 0.926, 0.936, 0.936], atol=1e-3)


def test_scaling_the_gain_by_omega_as_printed_would_be_unstable():
    settings = GreyBoxSettings()
    gain = settings.omega_o * np.array(settings.observer_gain)
    assert np.abs(np.linalg.eigvals(observer_matrices(settings.omega_o, gain))).max() > 1.04


def test_observer_recovers_gradient_and_curvature_of_a_noise_free_quadratic():
    # θ̂ held at 1.0: u'(1) = 2λ0 + λ1, u'' = 2λ0. The error decays at least as 0.936^i from
    # an initial error of the order of the signal; after 300 reaches that is < 1e-7 of it,
    # and 1e-6 relative leaves room for rounding in the tiny (a²·u''/4 ≈ 0.03) harmonic.
    p = GreyBoxPersonalizer(HELD)
    traj = run(GreyBoxPatient(ONE_REACH_LATE, noise_scale=0), p, iterations=300)
    assert_allclose(traj.gradient[-1], 2 * QUADRATIC[0] + QUADRATIC[1], rtol=1e-6)
    assert_allclose(traj.curvature[-1], 2 * QUADRATIC[0], rtol=1e-6)


def test_an_uncompensated_one_reach_delay_zeroes_the_curvature_estimate():
    # 90° at 2ω_o: demodulating without the known delay reads cos(90°) ≈ 0 of the curvature.
    p = GreyBoxPersonalizer(dataclasses.replace(HELD, relative_degree=0))
    traj = run(GreyBoxPatient(ONE_REACH_LATE, noise_scale=0), p, iterations=300)
    assert abs(traj.curvature[-1]) < 1e-6 * abs(2 * QUADRATIC[0])
    assert_allclose(traj.gradient[-1], math.cos(math.pi / 4) * (2 * QUADRATIC[0] + QUADRATIC[1]))


@pytest.mark.parametrize(
    ("gradient", "curvature", "newton", "delta"),
    [
        (10.0, -300.0, True, 10 / 300),  # |û'| < ε|û''|: Newton step to the estimated peak
        (-10.0, -300.0, True, -10 / 300),
        (100.0, -300.0, False, 100 / 400),  # outside the Newton region: c·û'
        (10.0, 300.0, False, 10 / 400),  # not concave: never Newton
        (1e6, -300.0, False, 0.5),  # clipped at the step limit
    ],
)
def test_switching_rule(gradient, curvature, newton, delta):
    d, is_newton = optimizer_step(GreyBoxSettings(), np.array([gradient]), np.array([curvature]))
    assert bool(is_newton[0]) is newton
    assert_allclose(d[0], delta)


def test_paper_gradient_branch_is_unscaled_and_unlimited():
    from personalizer import PAPER

    d, newton = optimizer_step(PAPER, np.array([1e6]), np.array([-300.0]))
    assert not newton[0] and d[0] == 1e6


def test_first_dither_period_only_initialises():
    p = GreyBoxPersonalizer()
    a, w = p.settings.dither_amplitude, p.settings.omega_o
    for i in range(1, 9):
        assert p.iteration == i
        assert_allclose(p.theta, 1.0 + a * math.sin(w * i))
        p.update(150.0 + 40 * (-1) ** i)
        assert p.theta_hat == 1.0 and p.last.mode == "init"
    p.update(150.0)
    assert p.last.mode in ("gradient", "newton")


@pytest.mark.parametrize("score", [1e300, -1e300, 0.0, 1e6])
def test_theta_stays_in_bounds_under_extreme_scores(score):
    p = GreyBoxPersonalizer()
    for i in range(60):
        p.update(score * (-1) ** (i // 3))
        assert 0.8 <= p.theta <= 2.4
        assert 0.8 + 0.02 <= p.theta_hat <= 2.4 - 0.02
