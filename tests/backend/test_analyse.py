"""`synergyfit analyse`: a session recorded elsewhere, read from a file a test makes."""

from pathlib import Path

import pytest

from backend import cli
from tests.personalizer.test_recorded import sweep_csv


def test_analyse_prints_the_recommendation_interval_and_verdict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "session.csv"
    file.write_text(sweep_csv(theta_star=1.6))
    assert cli.main(["analyse", str(file)]) == 0
    lines = dict(line.split(maxsplit=1) for line in capsys.readouterr().out.splitlines())
    assert lines["reaches"] == "80 (80 scored, 0 failed)"
    theta = float(lines["recommended"].split()[1])
    assert abs(theta - 1.6) <= 0.1
    low, high = (float(v) for v in lines["95"].split()[-1].split("–"))
    assert low < theta < high
    verdict, reason = lines["verdict"].split(": ", 1)
    assert verdict in ("converged", "not-converged", "not-found")
    assert reason


def test_analyse_reads_named_columns_and_a_cost_and_plots(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _header, *rows = sweep_csv(theta_star=1.4).splitlines()
    negated = [f"{t},{-float(s)}" for t, s in (row.split(",") for row in rows)]
    file = tmp_path / "session.csv"
    file.write_text("\n".join(["synergy,compensation", *negated]))
    plot = tmp_path / "map.png"
    argv = ["analyse", str(file), "--theta-column", "synergy", "--score-column", "compensation"]
    assert cli.main([*argv, "--cost", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    theta = float(out.split("recommended θ")[1].split()[0])
    assert abs(theta - 1.4) <= 0.1
    assert f"wrote {plot}" in out
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot.stat().st_size > 20_000


def test_analyse_names_the_line_of_a_bad_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "bad.csv"
    file.write_text("theta,score\n1.0,50\n1.1,fifty\n")
    assert cli.main(["analyse", str(file)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"synergyfit analyse: {file}: line 3: score 'fifty' is not a number\n"
