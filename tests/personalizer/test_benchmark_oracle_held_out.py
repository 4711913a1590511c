"""The comparison in `synergyfit benchmark`: the oracle, held-out and hard people, noise."""

import json

import numpy as np
from numpy.testing import assert_allclose

from backend.cli import main
from personalizer import SUBJECTS, GreyBoxPatient, oracle

SMALL = [
    "benchmark",
    "--subjects",
    "A,held-out",
    "--population",
    "6",
    "--population-seeds",
    "2",
    "--seeds",
    "3",
    "--noise-scales",
    "1,0.5",
    "--hard-ratio",
    "0.15",
    "--personalizers",
    "bayes-quadratic,bo-limited,oracle",
    "--speed-subjects",
    "0",
]


def test_the_oracle_walks_to_theta_star_at_the_step_limit():
    traj = oracle.run(GreyBoxPatient([SUBJECTS["A"], SUBJECTS["B"]], seed=0), iterations=12)
    for k, subject in enumerate((SUBJECTS["A"], SUBJECTS["B"])):
        expected = np.minimum(1.0 + 0.1 * np.arange(12), subject.theta_star)
        assert_allclose(traj.theta[:, k], expected, atol=1e-12)
        assert np.all(traj.theta_hat[:, k] == subject.theta_star)


def test_rows_per_noise_level_with_the_held_out_population_its_hard_part_and_regret_ratios(
    capsys,
):
    assert main([*SMALL, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["results"]
    groups = {r["subject"] for r in rows}
    assert "A" in groups and "held-out population(6, seed=2)" in groups
    hard = [g for g in groups if g.startswith("held-out") and "hard part: σ/|λ0| ≥ 0.15" in g]
    assert len(hard) == 1
    assert {r["noise_scale"] for r in rows} == {1.0, 0.5}
    for r in rows:
        if r["personalizer"] == "oracle":
            assert r["regret_ratio"] == 1.0 and r["within"] == 1.0 and r["settle_iteration"] == 1
        else:
            assert r["regret_ratio"] >= 1.0
        assert r["max_step"] <= 0.1 + 1e-12
    held_out = [r for r in rows if r["subject"] == "held-out population(6, seed=2)"]
    assert all(r["runs"] == 12 for r in held_out)


def test_the_table_says_where_the_goal_was_met(capsys):
    assert main(SMALL) == 0
    text = capsys.readouterr().out
    assert "noise × 1.0" in text and "noise × 0.5" in text and "÷oracle" in text
    assert "goal on held-out population(6, seed=2), own noise" in text
    goal = text.split("goal on held-out")[1].splitlines()
    assert any(line.startswith("bayes-quadratic") for line in goal)
