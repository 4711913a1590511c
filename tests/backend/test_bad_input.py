"""Bad input gets a 4xx that says what was wrong, and changes nothing."""

from datetime import UTC, datetime, timedelta

import jwt
import pytest

from tests.helpers import connected_session

NAN_SCORE = '{"iteration": 1, "score": NaN}'
BAD_REACHES = [
    # (body, expected status, a phrase the message must contain)
    (NAN_SCORE, 422, "finite"),
    ('{"iteration": 1, "score": Infinity}', 422, "finite"),
    ('{"iteration": 1, "end_error_cm": 1.0, "reach_time_s": -0.5}', 422, "greater than 0"),
    ('{"iteration": 1, "end_error_cm": "far", "reach_time_s": 1.0}', 422, "valid number"),
    ('{"iteration": 1, "score": 250}', 422, "less than or equal to 200.02"),
    ('{"iteration": 1, "score": -3}', 422, "greater than or equal to 0"),
    ('{"iteration": 1}', 422, "send score, or both end_error_cm and reach_time_s"),
    ('{"score": 100}', 422, "Field required"),
    ('{"iteration": 1, "score": 100, "reach_time_s": 1.0}', 422, "not both"),
    ('{"iteration": 0, "score": 100}', 422, "greater than or equal to 1"),
    ('{"iteration": 1, "score": 100, "colour": "red"}', 422, "Extra inputs"),
    ('{"iteration": 1, "score": 1', 422, "JSON"),
    ('{"iteration": 7, "score": 100}', 409, "expects iteration 1"),
]


def snapshot(client, auth, session_id):
    return (
        client.get(f"/api/sessions/{session_id}", headers=auth).json(),
        client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json(),
    )


@pytest.mark.parametrize(("body", "status", "phrase"), BAD_REACHES)
def test_a_bad_reach_is_refused_and_changes_nothing(client, auth, patient, body, status, phrase):
    session_id, device = connected_session(client, auth, patient)
    before = snapshot(client, auth, session_id)
    r = client.post(
        f"/api/sessions/{session_id}/reaches",
        content=body,
        headers={**device, "Content-Type": "application/json"},
    )
    assert r.status_code == status, r.text
    assert phrase in r.text
    assert snapshot(client, auth, session_id) == before


def test_a_device_token_of_another_session_is_refused(client, auth, patient):
    _, device = connected_session(client, auth, patient)
    other = client.post("/api/patients", json={"code": "P-002"}, headers=auth).json()
    second, _ = connected_session(client, auth, other)
    before = snapshot(client, auth, second)
    r = client.post(
        f"/api/sessions/{second}/reaches", json={"iteration": 1, "score": 100.0}, headers=device
    )
    assert r.status_code == 401 and r.json()["code"] == "device-token-wrong"
    assert "not a device token of this session" in r.json()["detail"]
    assert snapshot(client, auth, second) == before


def test_a_clinician_token_is_not_a_device_token(client, auth, patient):
    session_id, _ = connected_session(client, auth, patient)
    r = client.post(
        f"/api/sessions/{session_id}/reaches", json={"iteration": 1, "score": 100.0}, headers=auth
    )
    assert r.status_code == 401


def test_an_expired_sign_in_is_refused_with_the_reason(client, settings):
    claims = {"sub": "1", "exp": datetime.now(UTC) - timedelta(minutes=1)}
    expired = jwt.encode(claims, settings.signing_key(), algorithm="HS256")
    r = client.get("/api/patients", headers={"Authorization": f"Bearer {expired}"})
    assert r.status_code == 401 and r.json()["code"] == "sign-in-expired"
    assert "expired" in r.json()["detail"]
    forged = jwt.encode({**claims, "exp": datetime.now(UTC) + timedelta(hours=1)}, "not the key")
    r = client.get("/api/patients", headers={"Authorization": f"Bearer {forged}"})
    assert r.status_code == 401 and r.json()["code"] == "sign-in-invalid"


@pytest.mark.parametrize(
    ("method", "path", "status"),
    [
        ("get", "/api/patients/999", 404),
        ("get", "/api/sessions/999", 404),
        ("post", "/api/sessions/999/start", 404),
        ("post", "/api/patients/999/sessions", 404),
        ("get", "/api/sessions/abc", 422),
    ],
)
def test_unknown_ids(client, auth, method, path, status):
    body = {"task": "connected"} if path.endswith("/sessions") else None
    r = getattr(client, method)(path, headers=auth, **({"json": body} if body else {}))
    assert r.status_code == status
    if status == 404:
        assert r.json()["code"] == "not-found" and r.json()["kind"] in ("patient", "session")
        assert "no " in r.json()["detail"] and "999" in r.json()["detail"]
    else:
        assert r.json()["code"] == "invalid-input"


@pytest.mark.parametrize(
    ("body", "phrase"),
    [
        ({"task": "teleport"}, "Input should be"),
        ({"task": "simulated", "start_theta": 3.5}, "less than or equal to 3"),
        ({"task": "simulated", "iterations": 0}, "greater than or equal to 1"),
        ({"task": "simulated", "speed": -1}, "greater than 0"),
        ({"task": "simulated", "subject": "Z"}, "Input should be"),
        (
            {
                "task": "simulated",
                "subject": {"lam": [1, 2, 3], "phi": [[0, 1], [0, 0]], "gamma": [1, 0]},
            },
            "concave",
        ),
        ({"task": "simulated", "personalizer": "magic"}, "unknown personalizer"),
        ({"task": "simulated", "personalizer_settings": {"optimizer_gain": -1}}, "lie within"),
        ({"task": "simulated", "personalizer_settings": {"warp": 9}}, "warp"),
    ],
)
def test_a_bad_new_session_is_refused_and_creates_nothing(client, auth, patient, body, phrase):
    r = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert r.status_code == 422 and phrase in r.text
    assert r.json()["code"] in ("invalid-input", "invalid-settings")
    assert client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json() == []


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"code": ""}, "code"),
        ({"code": "P 1"}, "code"),
        ({"code": "P1", "upper_arm_cm": 5}, "upper_arm_cm"),
        ({"code": "P1", "side": "middle"}, "side"),
    ],
)
def test_a_bad_patient_names_its_field(client, auth, body, field):
    r = client.post("/api/patients", json=body, headers=auth)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-1] == field
    assert client.get("/api/patients", headers=auth).json() == []


DEVICE_ROUTES = {
    ("get", "/api/sessions/{session_id}/configure"),
    ("post", "/api/sessions/{session_id}/configured"),
}
"""The device's own routes besides its reaches: the θ for the prosthesis, its acknowledgement."""


def refusal(method: str, path: str) -> str:
    """The code of an anonymous request's 401: devices use a device token, and the replay
    opens in a tab from a signed link instead of a bearer header."""
    if "/reaches" in path or (method, path) in DEVICE_ROUTES:
        return "device-token-missing"
    return "link-invalid" if path.endswith("/replay") else "not-signed-in"


def test_every_route_with_patient_data_refuses_an_anonymous_request(client):
    open_routes = {"/api/health", "/api/auth/token"}
    checked = 0
    for path, operations in client.get("/openapi.json").json()["paths"].items():
        if path in open_routes:
            continue
        concrete = path.replace("{patient_id}", "1").replace("{session_id}", "1")
        for method in operations:
            r = client.request(method, concrete)
            assert r.status_code == 401, (method, path, r.status_code)
            assert r.json()["code"] == refusal(method, path), (method, path)
            checked += 1
    assert checked >= 15


def test_the_event_stream_refuses_an_anonymous_watcher(client, auth, patient):
    session_id, _ = connected_session(client, auth, patient)
    with client.websocket_connect(f"/api/sessions/{session_id}/events") as ws:
        refusal = ws.receive_json()
        assert refusal["status"] == 401 and refusal["code"] == "sign-in-invalid"
