import json

import numpy as np
from numpy.testing import assert_allclose

from personalizer import SUBJECTS, GreyBoxPatient, population


def steady_state_gain(subject) -> float:
    phi, gamma, psi = (np.array(x, dtype=float) for x in (subject.phi, subject.gamma, subject.psi))
    return float(psi @ np.linalg.solve(np.eye(2) - phi, gamma))


def test_paper_subjects_have_their_published_optimum_and_unity_gain():
    assert_allclose(SUBJECTS["A"].theta_star, 529.18 / (2 * 158.15))
    assert_allclose(SUBJECTS["B"].theta_star, 342.13 / (2 * 96.18))
    for subject in SUBJECTS.values():
        assert_allclose(steady_state_gain(subject), 1.0, atol=2e-3)  # the paper's rounding


def test_population_is_reproducible_concave_stable_and_unity_gain():
    people = population(300, seed=4)
    assert people == population(300, seed=4) and people != population(300, seed=5)
    for person in people:
        assert person.lam[0] < 0 and 1.1 <= person.theta_star <= 2.1
        assert np.abs(np.linalg.eigvals(np.array(person.phi))).max() < 1
        assert_allclose(steady_state_gain(person), 1.0, rtol=1e-9)
    undershoot = np.mean([p.gamma[0] < 0 for p in people])
    assert 0.35 < undershoot < 0.65


def test_a_held_synergy_settles_to_the_preference_map():
    patient = GreyBoxPatient(SUBJECTS["B"], noise_scale=0)
    scores = [patient.reach(1.2) for _ in range(3)] + [patient.reach(1.8) for _ in range(40)]
    assert_allclose(scores[0], SUBJECTS["B"].preference(1.2), rtol=2e-3)  # B: G_ss = 0.998
    assert scores[3] == scores[2]  # the score of reach i shows θ up to reach i - 1
    assert scores[4] < scores[3]  # B undershoots after the change of θ (Γ[0] < 0) ...
    assert_allclose(scores[-1], SUBJECTS["B"].preference(1.8), rtol=2e-3)  # ... then adapts


def test_noise_has_the_subjects_sigma_and_is_seeded():
    patient = GreyBoxPatient([SUBJECTS["A"]] * 20_000, seed=1)
    scores = patient.reach(np.full(20_000, 1.5))
    assert_allclose(scores.std(), SUBJECTS["A"].sigma, rtol=0.03)
    assert_allclose(GreyBoxPatient([SUBJECTS["A"]] * 20_000, seed=1).reach(1.5), scores)


def test_patient_state_resumes_exactly():
    patient = GreyBoxPatient(SUBJECTS["A"], seed=9)
    for theta in (1.0, 1.1, 1.2):
        patient.reach(theta)
    resumed = GreyBoxPatient.from_state(json.loads(json.dumps(patient.state)))
    assert [resumed.reach(t) for t in (1.3, 1.4)] == [patient.reach(t) for t in (1.3, 1.4)]
