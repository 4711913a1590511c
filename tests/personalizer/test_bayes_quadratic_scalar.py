"""The scalar update of one session agrees with the batched step to 1e-9, reach by reach."""

import math
import random

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, GreyBoxPatient, Prior, population
from personalizer.bayes_quadratic import BayesQuadraticPersonalizer
from personalizer.bayes_quadratic_scalar import ScalarBayesQuadratic
from personalizer.one_session import resumed

SETTINGS = [
    {},
    {"outlier_dof": math.inf, "relative_degree": 0, "init_iterations": 3},
    {"relative_degree": 2, "unit_reaches": 6, "samples": 64, "change_threshold": 2.0},
    {"dither_amplitude": 0.05, "explore_hold": 3, "optimizer_gain": 0.4},
    {"learning_weight": 10.0, "sigma_weight": 0.5, "learning_reaches": 40.0},
]


def numbers(state: dict) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(state[k], dtype=float)) for k in sorted(state)])


def compare(batched: BayesQuadraticPersonalizer, scalar: ScalarBayesQuadratic) -> None:
    assert scalar.iteration == batched.iteration
    assert_allclose(
        numbers(scalar.changing_state), numbers(batched.changing_state), rtol=1e-9, atol=1e-9
    )
    if batched.last is not None:
        b, s = batched.last, scalar.last
        assert s.mode == b.mode
        for name in (
            "theta",
            "theta_hat",
            "filtered_score",
            "gradient",
            "curvature",
            "uncertainty",
        ):
            assert getattr(s, name) == pytest.approx(getattr(b, name), rel=1e-9, abs=1e-9), name


def session(seed: int, settings: dict, prior: Prior | None, reaches: int = 120) -> None:
    rng = random.Random(seed)
    person = GreyBoxPatient(population(1, seed)[0] if seed % 2 else SUBJECTS["B"], seed=seed)
    batched = BayesQuadraticPersonalizer(prior=prior, **settings)
    scalar = ScalarBayesQuadratic.from_state(batched.state)
    compare(batched, scalar)
    held = None
    for i in range(reaches):
        if i % 37 == 20:  # a clinician holds θ for a few reaches
            held = round(rng.uniform(0.9, 2.3), 3)
        elif i % 37 == 26:
            held = None
        theta = batched.theta if held is None else held
        score = float(person.reach(theta)) * (3.0 if i > 70 else 1.0)  # the scale moves too
        if i % 29 == 17:
            score += rng.choice((-80.0, 60.0))  # a reach that went wrong
        batched.update(score, theta=held)
        scalar.update(score, theta=held)
        compare(batched, scalar)


@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_scalar_update_agrees_with_the_batched_step(seed, settings):
    session(seed, settings, prior=None)


@pytest.mark.parametrize("seed", [4, 5])
def test_the_scalar_update_agrees_from_a_warm_start(seed):
    session(seed, {}, prior=Prior(theta=1.7, sd=0.06))


def test_absurd_scores_take_the_batched_step_and_still_agree():
    batched = BayesQuadraticPersonalizer(outlier_dof=math.inf)
    scalar = ScalarBayesQuadratic.from_state(batched.state)
    for score in (100.0, 101.0, 99.0, 100.5, 1e300, -1e300, 1e308, 100.0):
        batched.update(score)
        scalar.update(score)
        compare(batched, scalar)


def test_the_live_path_resumes_the_default_on_the_scalar_update():
    batched = BayesQuadraticPersonalizer()
    stored = batched.changing_state
    p = resumed("bayes-quadratic", batched.state["settings"], stored)
    assert isinstance(p, ScalarBayesQuadratic) and p.changing_state == stored
    assert not isinstance(resumed("grey-box", *_state_of("grey-box")), ScalarBayesQuadratic)


def _state_of(tuning: str) -> tuple[dict, dict]:
    from personalizer import create

    state = create(tuning).state
    return state["settings"], {k: v for k, v in state.items() if k not in ("kind", "settings")}
