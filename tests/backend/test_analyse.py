"""`synergyfit analyse`: a session recorded elsewhere, read from a file a test makes."""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from backend import cli
from tests.personalizer.sessions import plain_session, sweep_csv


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


def _study_file(tmp_path: Path) -> tuple[Path, np.ndarray]:
    """A session of paper-as-run's plain equations as a file of θ and cost, with one failed
    reach, written at full precision."""
    thetas, scores, _ = plain_session()
    rows = [f"{t!r},{-s!r},0" for t, s in zip(thetas.tolist(), scores.tolist(), strict=True)]
    rows.insert(30, f"{float(thetas[30])!r},,1")  # failed: repeated at the same θ
    file = tmp_path / "study.csv"
    file.write_text("\n".join(["theta,cost,failed", *rows]))
    return file, np.insert(thetas, 30, thetas[30])


def _analyse_proposals(file: Path, out: Path, personalizer: str, *flags: str) -> int:
    """`analyse` on the study file (its cost column) with --proposals `out`."""
    argv = ["analyse", str(file), "--score-column", "cost", "--cost"]
    return cli.main([*argv, "--personalizer", personalizer, "--proposals", str(out), *flags])


def _proposals(path: Path) -> tuple[list[str], np.ndarray]:
    header, *rows = path.read_text().splitlines()
    return header.split(","), np.array([[float(v) for v in row.split(",")] for row in rows])


def test_proposals_of_the_controller_that_ran_are_the_recorded_theta(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file, thetas = _study_file(tmp_path)
    out = tmp_path / "proposals.csv"
    assert _analyse_proposals(file, out, "paper-as-run") == 0
    printed = capsys.readouterr().out
    assert "personalizer     paper-as-run" in printed
    assert "proposals        median |θ_proposed − θ_recorded| 0.000, largest 0.000" in printed
    assert f"wrote {out}" in printed
    header, table = _proposals(out)
    assert header == ["iteration", "theta_recorded", "theta_proposed"]
    assert_array_equal(table[:, 0], np.arange(1, len(thetas) + 1))
    assert_array_equal(table[:, 1], thetas)
    assert_allclose(table[:, 2], thetas, rtol=0, atol=1e-9)


def test_proposals_of_another_personalizer_say_how_far_it_is_from_what_ran(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file, thetas = _study_file(tmp_path)
    out = tmp_path / "proposals.csv"
    assert (
        _analyse_proposals(file, out, "grey-box", "--theta-min", "0.9", "--theta-max", "2.2") == 0
    )
    printed = capsys.readouterr().out
    _, table = _proposals(out)
    distance = np.abs(table[:, 2] - thetas)
    line = next(line for line in printed.splitlines() if line.startswith("proposals"))
    assert line.endswith(f"{np.median(distance):.3f}, largest {distance.max():.3f}")
    assert distance.max() > 0.1 and table[:, 2].min() >= 0.9 and table[:, 2].max() <= 2.2
    assert table[30, 2] == table[31, 2]  # the failed reach: the same θ proposed again


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--theta-min", "1.2"], "the first recorded θ 1.0 is outside the range [1.2, 2.6]"),
        (["--theta-max", "3.5"], "must lie within [0.5, 3]"),
    ],
)
def test_proposals_that_cannot_be_made_are_refused_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], message: str
) -> None:
    file, _ = _study_file(tmp_path)
    out = tmp_path / "proposals.csv"
    assert _analyse_proposals(file, out, "paper-as-run", *flags) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and not out.exists()
    assert captured.err.startswith("synergyfit analyse: --proposals: ")
    assert message in captured.err
