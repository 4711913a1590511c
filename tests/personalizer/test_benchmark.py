import json

from backend.cli import main
from personalizer import TUNINGS, registry


def test_benchmark_json_has_a_row_per_subject_and_personalizer(capsys):
    assert main(["benchmark", "--seeds", "4", "--json", "--speed-subjects", "60"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {(r["subject"], r["personalizer"]): r for r in out["results"]}
    names = (*TUNINGS, "oracle")
    assert set(rows) == {(s, p) for s in "AB" for p in names}
    for row in rows.values():
        assert row["runs"] == 4 and 0 <= row["within"] <= 1 and row["max_step"] >= 0
    assert [m["personalizer"] for m in out["speed"]] == ["grey-box", registry.DEFAULT]
    assert all(m["speed_subjects"] == 60 and m["ratio"] > 0 for m in out["speed"])


def test_benchmark_prints_tables_and_draws_the_plot(capsys, tmp_path):
    png = tmp_path / "bench.png"
    args = ["benchmark", "--subjects", "A,population", "--population", "5", "--seeds", "3"]
    assert main([*args, "--speed-subjects", "0", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "subject A" in text and "subject population(5, seed=1)" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
