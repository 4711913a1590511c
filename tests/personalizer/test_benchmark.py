import json

from backend.cli import main
from personalizer import TUNINGS, registry, verdict
from personalizer.benchmark.suite import run_suite, scenario_group, scenario_groups
from personalizer.benchmark.verdict_tuning import tune
from personalizer.scenarios import SCENARIOS, TUNING


def test_benchmark_json_has_a_row_per_subject_and_personalizer(capsys):
    assert main(["benchmark", "--seeds", "4", "--json", "--speed-subjects", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {(r["subject"], r["personalizer"]): r for r in out["results"]}
    names = (*TUNINGS, "oracle")
    assert set(rows) == {(s, p) for s in "AB" for p in names}
    for row in rows.values():
        assert row["runs"] == 4 and 0 <= row["within"] <= 1 and row["max_step"] >= 0
    assert [m["personalizer"] for m in out["speed"]] == ["grey-box", registry.DEFAULT]
    assert all(m["speed_subjects"] == 2 and m["ratio"] > 0 for m in out["speed"])


def test_benchmark_prints_tables_and_draws_the_plot(capsys, tmp_path):
    png = tmp_path / "bench.png"
    args = ["benchmark", "--subjects", "A,population", "--population", "5", "--seeds", "3"]
    assert main([*args, "--speed-subjects", "0", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "subject A" in text and "subject population(5, seed=1)" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_scenarios_print_every_personalizer_with_coverage_verdicts_and_the_goals(capsys):
    small = ["--population", "4", "--population-seeds", "2", "--speed-subjects", "0"]
    assert main(["benchmark", "--scenarios", "jump,short", *small]) == 0
    text = capsys.readouterr().out
    for scenario in ("jump (held-out 4×2, seed=2)", "short (held-out 4×2, seed=2)"):
        assert f"subject {scenario}" in text
    assert "cover±2sd" in text and "precision" in text and "within@stop" in text
    assert "== 40/150 reaches per session" in text
    assert f"scenario goals for {registry.DEFAULT}" in text
    table = text.split("subject jump")[1].split("subject")[0]
    assert {line.split()[0] for line in table.splitlines()[2:] if line} == {*TUNINGS, "oracle"}
    verdicts = text.split("verdicts (")[1].split("subject jump")[1].split("subject")[0]
    assert {line.split()[0] for line in verdicts.splitlines()[2:] if line} == set(TUNINGS)
    glance = text.split("at a glance")[1].splitlines()[1].split()
    assert glance == ["group", *TUNINGS]  # paper-as-run too: every registered personalizer


def test_json_rows_carry_the_verdict_stop_and_warm_start_figures(capsys):
    args = ["benchmark", "--scenarios", "stationary", "--population", "3", "--population-seeds"]
    names = "bayes-quadratic,grey-box,oracle"
    assert (
        main(
            [
                *args,
                "2",
                "--personalizers",
                names,
                "--speed-subjects",
                "0",
                "--warm-start",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    for row in out["results"]:
        assert row["out_of_range"] == 0 and 1 <= row["stop_reach"] <= 150
        assert 0 <= row["converged"] <= 1 and 0 <= row["within_at_stop"] <= 1
    grey = next(r for r in out["results"] if r["personalizer"] == "grey-box")
    assert grey["coverage"] is None and grey["converged"] == 0 and grey["precision"] is None
    warm = {(r["personalizer"], r["case"], r["start"]) for r in out["warm_start"]}
    assert warm == {
        (p, c, s)
        for p in ("bayes-quadratic", "grey-box")
        for c in ("right", "moved")
        for s in ("warm", "cold")
    }


def test_tune_verdict_scores_the_candidate_thresholds(capsys):
    args = ["benchmark", "--tune-verdict", "--scenarios", "stationary", "--scenario-seed", "1"]
    assert main([*args, "--population", "3", "--population-seeds", "2"]) == 0
    text = capsys.readouterr().out
    assert "verdict thresholds on these sessions" in text and "worst" in text
    assert "precision  recall holds" in text and "within@stop" in text
    assert "stationary (tuning 3×2" in text


def test_the_tuning_reads_the_sessions_the_suite_reports():
    # a warm-started group in its own range (0.8-2.6): the tuning's figures for the product's
    # rule are the suite's row, so thresholds are chosen on the sessions the benchmark reports
    group = scenario_group("realistic-warm", TUNING, people=20, seeds=2)
    (row,) = run_suite([group], [registry.DEFAULT])
    product = next(c for c in tune([group]) if c.rule == verdict.DEFAULT)
    (score,) = product.groups
    assert row.converged > 0 and score.sessions == row.runs == 40
    assert (score.within, score.converged, score.precision) == (
        row.within,
        row.converged,
        row.precision,
    )
    assert (score.stop_reach, score.within_at_stop) == (row.stop_reach, row.within_at_stop)


def test_every_scenario_is_one_group_once():
    labels = [g.label.split(" (")[0] for g in scenario_groups(None)]
    assert labels == list(SCENARIOS)
    assert [g.label.split(" (")[0] for g in scenario_groups(["realistic", "realistic-lag"])] == [
        "realistic",
        "realistic-60",
        "realistic-lag",
        "realistic-warm",
    ]
