"""The scalar updates of one session agree with the batched steps to 1e-9, reach by reach."""

import json
import math
import random

import numpy as np
import pytest
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, GreyBoxPatient, Prior, population
from personalizer.bayes_evidence import BayesEvidencePersonalizer
from personalizer.bayes_evidence_local import BayesEvidenceLocalPersonalizer
from personalizer.bayes_evidence_scalar import (
    ScalarBayesEvidence,
    ScalarBayesEvidenceLocal,
    ScalarBayesLearningFit,
)
from personalizer.bayes_learning_fit import BayesLearningFitPersonalizer
from personalizer.bayes_quadratic import BayesQuadraticPersonalizer
from personalizer.bayes_quadratic_scalar import ScalarBayesQuadratic
from personalizer.kinematic import Arm, KinematicPatient
from personalizer.one_session import resumed
from personalizer.scenarios import SCENARIOS, TUNING
from personalizer.simulate import scored_reach

PAIRS = [
    (BayesQuadraticPersonalizer, ScalarBayesQuadratic),
    (BayesEvidencePersonalizer, ScalarBayesEvidence),
    (BayesEvidenceLocalPersonalizer, ScalarBayesEvidenceLocal),
    (BayesLearningFitPersonalizer, ScalarBayesLearningFit),
]
"""Each batched algorithm and its scalar update."""

SETTINGS = [
    {},
    {"outlier_dof": math.inf, "relative_degree": 0, "init_iterations": 3},
    {"relative_degree": 2, "unit_reaches": 6, "samples": 64, "change_threshold": 2.0},
    {"dither_amplitude": 0.05, "explore_hold": 3, "optimizer_gain": 0.4, "explore_floor": 0.1},
    {"learning_weight": 10.0, "sigma_weight": 0.5, "learning_reaches": 40.0},
    {"explore_floor": 0.055, "wide_probe": 0.2, "wide_from": 15, "explore_hold": 7},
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


def session(
    pair, seed: int, settings: dict, prior: Prior | None, reaches: int = 120, person=None
) -> None:
    rng = random.Random(seed)
    if person is None:
        person = GreyBoxPatient(population(1, seed)[0] if seed % 2 else SUBJECTS["B"], seed=seed)
    batched = pair[0](prior=prior, **settings)
    scalar = pair[1].from_state(batched.state)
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


@pytest.mark.parametrize("pair", PAIRS)
@pytest.mark.parametrize("settings", SETTINGS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_scalar_update_agrees_with_the_batched_step(pair, seed, settings):
    session(pair, seed, settings, prior=None)


@pytest.mark.parametrize("pair", PAIRS)
@pytest.mark.parametrize("seed", [4, 5])
def test_the_scalar_update_agrees_from_a_warm_start(pair, seed):
    session(pair, seed, {}, prior=Prior(theta=1.7, sd=0.06))


class _OneOf:
    """One session of a realistic population (its `reach` takes and gives floats)."""

    def __init__(self, name: str, seed: int) -> None:
        self.patient = SCENARIOS[name].patient(TUNING, people=seed + 1, seeds=1, noise_seed=seed)
        self.seed = seed

    def reach(self, theta: float) -> float:
        return self.patient.reach(theta)[self.seed]


@pytest.mark.parametrize("pair", PAIRS[1:])
@pytest.mark.parametrize("name", ["realistic", "realistic-lag", "stationary"])
@pytest.mark.parametrize("seed", [0, 3])
def test_the_evidence_scalar_update_agrees_as_the_filters_trade_places(pair, name, seed):
    # a learning patient hands the estimate to the learner filter, a stationary one keeps it
    session(pair, seed, {}, prior=None, reaches=150, person=_OneOf(name, seed))


class _Kinematic:
    """A kinematic person: a change of θ costs it (κ's evidence grows, its gate reads it)."""

    def __init__(self, seed: int) -> None:
        self.person = KinematicPatient(Arm(), seed)

    def reach(self, theta: float) -> float:
        return scored_reach(self.person, theta)


@pytest.mark.parametrize("pair", PAIRS)
@pytest.mark.parametrize("seed", [3, 5])
@pytest.mark.parametrize("wide_probe", [0.0, 0.22])
def test_the_scalar_update_agrees_where_a_change_of_theta_costs(pair, seed, wide_probe):
    # the gate at 2 sds holds the upward side at most of the reaches where it counts (a rise,
    # the belief closed; measured over seeds 3 and 5: 91 of 112 to 167 of 186 for the pairs);
    # with wide probes, the same gate keeps the targets of such a patient near θ̂
    settings = {"explore_floor": 0.055, "explore_scale": 1.9, "change_cost_gate": 2.0}
    settings["wide_probe"] = wide_probe
    session(pair, seed, settings, prior=None, reaches=150, person=_Kinematic(seed))


@pytest.mark.parametrize(
    ("pair", "settings"),
    [
        (PAIRS[2], {}),
        (PAIRS[2], {"refit_every": 3, "bandwidth": 0.1}),
        (PAIRS[3], {}),
        (PAIRS[3], {"refit_every": 3, "learning_bandwidth": 0.1}),
    ],
)
def test_the_refit_runs_and_agrees_on_a_learner(pair, settings):
    # realistic sessions of the tuning population: the refit stands for the learner filter
    for seed in (1, 2):
        session(pair, seed, settings, prior=None, reaches=150, person=_OneOf("realistic", seed))
        p, person = pair[0](**settings), _OneOf("realistic", seed)
        found = 0.0
        for _ in range(150):
            p.update(person.reach(p.theta))
            found += p.changing_state["local_found"]
        assert found >= 30, seed


@pytest.mark.parametrize("pair", PAIRS)
def test_absurd_scores_take_the_batched_step_and_still_agree(pair):
    batched = pair[0](outlier_dof=math.inf)
    scalar = pair[1].from_state(batched.state)
    for score in (100.0, 101.0, 99.0, 100.5, 1e300, -1e300, 1e308, 100.0):
        batched.update(score)
        scalar.update(score)
        compare(batched, scalar)


@pytest.mark.parametrize(
    ("tuning", "pair"),
    [
        ("bayes-quadratic", PAIRS[0]),
        ("bayes-evidence", PAIRS[1]),
        ("bayes-evidence-local", PAIRS[2]),
        ("bayes-learning-fit", PAIRS[3]),
    ],
)
def test_the_live_path_resumes_on_the_scalar_update(tuning, pair):
    batched = pair[0]()
    stored = batched.changing_state
    p = resumed(tuning, batched.state["settings"], stored)
    assert type(p) is pair[1] and p.changing_state == stored
    assert not isinstance(resumed("grey-box", *_state_of("grey-box")), ScalarBayesQuadratic)


def _state_of(tuning: str) -> tuple[dict, dict]:
    from personalizer import create

    state = create(tuning).state
    return state["settings"], {k: v for k, v in state.items() if k not in ("kind", "settings")}


def test_resuming_gives_the_batched_round_trip_and_refuses_what_it_refuses():
    batched = BayesLearningFitPersonalizer()
    for score in (100.0, 90.0, 95.0):
        batched.update(score)
    state = json.loads(json.dumps(batched.state))
    expected = BayesLearningFitPersonalizer.from_state(state).changing_state
    p = ScalarBayesLearningFit.from_state(state)
    assert p.changing_state == expected and p.settings == batched.settings
    # the settings are made and checked once, then shared by every resume of the same ones
    assert ScalarBayesLearningFit.from_state(json.loads(json.dumps(state))).settings is p.settings
    # a value not in the form JSON holds takes numpy's round trip, as the batched resume does
    odd = state | {"cusum": (np.float64(0.5), 0.0), "theta": np.float64(state["theta"])}
    resumed_odd = ScalarBayesLearningFit.from_state(odd).changing_state
    assert resumed_odd == BayesLearningFitPersonalizer.from_state(odd).changing_state
    assert type(resumed_odd["theta"]) is float and resumed_odd["cusum"] == [0.5, 0.0]
    with pytest.raises(ValueError, match="cannot resume"):
        ScalarBayesLearningFit.from_state(state | {"kind": "bayes-evidence"})
    for bad in ({"init_iterations": 8.0}, {"init_iterations": True}, {"learning_sure": -1.0}):
        with pytest.raises(ValueError):
            ScalarBayesLearningFit.from_state(state | {"settings": state["settings"] | bad})
