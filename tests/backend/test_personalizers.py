"""GET /api/personalizers: what the new-session form offers, read from personalizer.TUNINGS."""

import personalizer
from personalizer import registry


def test_every_tuning_is_listed_default_first_with_its_settings(client, auth):
    answer = client.get("/api/personalizers", headers=auth)
    assert answer.status_code == 200, answer.text
    tunings = answer.json()
    assert tunings[0]["name"] == registry.DEFAULT
    assert sorted(t["name"] for t in tunings) == sorted(personalizer.TUNINGS)
    assert [t["name"] for t in tunings if t["default"]] == [registry.DEFAULT]
    grey = {s["name"]: s for s in next(t for t in tunings if t["name"] == "grey-box")["settings"]}
    assert "theta_0" not in grey  # a session sets it from start_theta
    assert grey["optimizer_gain"] == {
        "name": "optimizer_gain",
        "default": 0.1,
        "kind": "number",
        "nullable": False,
        "minimum": 0.0,
        "maximum": 10.0,
    }
    assert grey["init_iterations"]["kind"] == "integer"
    assert grey["init_iterations"]["default"] == 8
    assert grey["step_limit"]["nullable"] is True
    assert grey["observer_gain"]["kind"] == "numbers"
    paper = next(t for t in tunings if t["name"] == "paper")["settings"]
    assert next(s for s in paper if s["name"] == "step_limit")["default"] is None


def test_needs_a_signed_in_clinician(client):
    assert client.get("/api/personalizers").status_code == 401


def test_each_tuning_has_a_human_name_and_a_one_line_description(client, auth):
    assert set(registry.PLAIN_WORDS) == set(personalizer.TUNINGS)  # a new tuning needs words
    tunings = client.get("/api/personalizers", headers=auth).json()
    labels = [t["label"] for t in tunings]
    assert len(set(labels)) == len(labels)
    for tuning in tunings:
        assert tuning["label"] and "-" not in tuning["label"].split()[0], tuning
        assert 20 < len(tuning["description"]) <= 120 and "\n" not in tuning["description"]
