import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from personalizer import TUNINGS, GreyBoxPatient, Prior, population, run_batch
from personalizer.simulate import Scalar, drive


@pytest.mark.parametrize("name", list(TUNINGS))
def test_vectorised_run_equals_the_scalar_update_loop(name):
    algorithm, settings = TUNINGS[name]
    people = population(7, seed=3)
    batch = run_batch(GreyBoxPatient(people, seed=5), algorithm, settings, iterations=150)

    patient = GreyBoxPatient(people, seed=5)  # the same people and the same noise draws
    personalizers = [algorithm(settings) for _ in people]
    rows = []
    for _ in range(150):
        theta = np.array([p.theta for p in personalizers])
        scores = patient.reach(theta)
        for p, score in zip(personalizers, scores, strict=True):
            p.update(score)
        rows.append(
            (
                theta,
                scores,
                [p.theta_hat for p in personalizers],
                [p.last.gradient for p in personalizers],
            )
        )
    theta, scores, theta_hat, gradient = (np.array(c) for c in zip(*rows, strict=True))
    assert_array_equal(batch.theta, theta)
    assert_array_equal(batch.score, scores)
    assert_array_equal(batch.theta_hat, theta_hat)
    assert_array_equal(batch.gradient, gradient)


def test_a_subject_does_not_depend_on_who_else_is_in_the_batch():
    algorithm, settings = TUNINGS["grey-box"]
    people = population(50, seed=3)
    alone = run_batch(GreyBoxPatient(people[:1], noise_scale=0), algorithm, settings)
    crowd = run_batch(GreyBoxPatient(people, noise_scale=0), algorithm, settings)
    for field in dataclasses.fields(alone):
        assert_array_equal(getattr(alone, field.name)[..., 0], getattr(crowd, field.name)[..., 0])


@pytest.mark.parametrize("name", ["bayes-quadratic", "bo-limited", "grey-box"])
def test_with_priors_the_vectorised_run_equals_personalizers_made_with_them(name):
    algorithm, settings = TUNINGS[name]
    people = population(4, seed=3)
    priors = [Prior(theta, 0.05) for theta in (1.2, 1.5, 1.9, 2.2)]
    batch = run_batch(GreyBoxPatient(people, seed=5), algorithm, settings, 40, priors)
    loop = drive(
        GreyBoxPatient(people, seed=5), Scalar([algorithm(settings, prior=p) for p in priors]), 40
    )
    for field in ("theta", "score", "theta_hat", "uncertainty"):
        assert_array_equal(getattr(batch, field), getattr(loop, field))
    assert_array_equal(batch.theta[0], [algorithm(settings, prior=p).theta for p in priors])
