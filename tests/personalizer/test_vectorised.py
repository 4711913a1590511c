import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from personalizer import TUNINGS, GreyBoxPatient, population, run_batch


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
