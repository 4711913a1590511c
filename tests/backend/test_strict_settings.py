"""A new session's personalizer settings are checked at creation, by JSON type and bounds, for
every registered personalizer (generated from the registry, so a new tuning is covered)."""

import pytest

import personalizer
from backend.api.routes.personalizers import NOT_A_SETTING
from tests.personalizer.tunings import TUNINGS, fields, numeric_kind, shaped


def wrong_values(name: str) -> list[tuple[str, object]]:
    """(setting, a value of the wrong type or out of bounds) for every numeric setting."""
    wrong = []
    for setting, default, (low, _) in fields(name):
        kind = numeric_kind(name, setting)
        if kind is None or setting in NOT_A_SETTING:
            continue
        wrong += [(setting, shaped(default, True)), (setting, shaped(default, False))]
        if kind is int:
            wrong.append((setting, shaped(default, float(low))))
        wrong.append((setting, shaped(default, low - 1)))
    return wrong


@pytest.mark.parametrize("name", TUNINGS)
def test_a_wrongly_typed_or_unbounded_setting_is_refused_at_creation(client, auth, patient, name):
    url = f"/api/patients/{patient['id']}/sessions"
    for setting, value in wrong_values(name):
        body = {
            "task": "connected",
            "personalizer": name,
            "personalizer_settings": {setting: value},
        }
        answer = client.post(url, json=body, headers=auth)
        assert answer.status_code == 422, (setting, value, answer.text)
        assert answer.json()["code"] == "invalid-settings", answer.text
        assert setting in answer.json()["detail"]
    assert client.get(url, headers=auth).json() == []


def test_a_bool_for_the_relative_degree_no_longer_wedges_a_session(client, auth, patient):
    body = {"task": "connected", "personalizer_settings": {"relative_degree": True}}
    answer = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert answer.status_code == 422 and answer.json()["code"] == "invalid-settings"
    assert "relative_degree must be an integer" in answer.json()["detail"]


def test_the_bounds_are_published_with_the_settings(client, auth):
    listed = {t["name"]: t for t in client.get("/api/personalizers", headers=auth).json()}
    for name in personalizer.TUNINGS:
        published = {s["name"]: (s["minimum"], s["maximum"]) for s in listed[name]["settings"]}
        for setting, _, (low, high) in fields(name):
            if setting not in NOT_A_SETTING:
                assert published[setting] == (low, high if high != float("inf") else None)
