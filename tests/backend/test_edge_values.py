"""Values at the edges of what the API documents get their 4xx, on SQLite and on PostgreSQL:
audit filters (a plain date, offsets that leave the calendar in UTC, a NUL), a settings key
that is not UTF-8, and the top iteration a reach may name."""

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.schemas import MAX_ID, PATIENT_CODE
from tests.helpers import connected_session, sign_in

BAD_AUDIT_FILTERS = [
    {"since": "2026-01-01"},
    {"since": "2026-01-01T00:00:00"},
    {"since": "0001-01-01T00:00:00+14:00"},
    {"until": "9999-12-31T23:59:59-14:00"},
    {"action": "a\x00b"},
    {"action": "sign-in\n"},
]


def test_audit_filters_at_the_edges_are_refused_not_crashed(any_database):
    with TestClient(create_app(any_database)) as client:
        auth = sign_in(client)
        for params in BAD_AUDIT_FILTERS:
            answer = client.get("/api/audit", params=params, headers=auth)
            assert answer.status_code == 422, (params, answer.text)
            assert answer.json()["code"] == "invalid-input"
        kept = client.get(
            "/api/audit",
            params={"since": "0001-01-01T00:00:00Z", "until": "9999-12-31T23:59:59Z"},
            headers=auth,
        )
        assert kept.status_code == 200 and [e["action"] for e in kept.json()] == ["sign-in"]
        offset = client.get(
            "/api/audit", params={"since": "2000-01-01T00:00:00+14:00"}, headers=auth
        )
        assert offset.status_code == 200 and len(offset.json()) == 1


def test_a_settings_key_with_a_lone_surrogate_is_a_422(client, auth, patient):
    body = '{"task": "connected", "personalizer_settings": {"theta\\ud800": 1.0}}'
    answer = client.post(
        f"/api/patients/{patient['id']}/sessions",
        content=body,
        headers={**auth, "Content-Type": "application/json"},
    )
    assert answer.status_code == 422, answer.text
    assert answer.json()["code"] == "invalid-settings"
    assert "theta\\ud800" in answer.json()["detail"]


def test_the_top_iteration_is_out_of_order_over_rest_and_the_socket(any_database):
    with TestClient(create_app(any_database)) as client:
        auth = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=auth).json()
        session_id, device = connected_session(client, auth, patient)
        reach = {"iteration": MAX_ID, "score": 100.0}
        answer = client.post(f"/api/sessions/{session_id}/reaches", json=reach, headers=device)
        assert answer.status_code == 409, answer.text
        assert answer.json()["code"] == "iteration-out-of-order"
        with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
            assert ws.receive_json()["iteration"] == 1
            ws.send_json(reach)
            refusal = ws.receive_json()
            assert (refusal["type"], refusal["status"]) == ("error", 409), refusal
            ws.send_json({"iteration": 1, "score": 100.0})
            assert ws.receive_json()["iteration"] == 2


def test_an_api_path_is_answered_by_the_api_not_the_dashboard(client, auth, patient):
    wrong_method = client.delete(f"/api/patients/{patient['id']}", headers=auth)
    assert wrong_method.status_code == 405 and wrong_method.json()["code"] == "method-not-allowed"
    assert "PATCH" in wrong_method.headers["allow"]
    token_read = client.get("/api/auth/token")
    assert token_read.status_code == 405 and token_read.headers["allow"] == "POST"
    missing = client.get("/api/no-such-thing", headers=auth)
    assert missing.status_code == 404 and missing.json()["code"] == "not-found"
    assert client.get("/").status_code == 200  # the dashboard itself


def test_the_patient_code_pattern_is_published(client):
    code = client.get("/openapi.json").json()["components"]["schemas"]["PatientIn"]
    assert code["properties"]["code"]["pattern"] == PATIENT_CODE


def test_a_simulated_person_with_huge_parameters_is_refused_at_creation(client, auth, patient):
    subject = {"lam": [-1e300, 1.0, 1.0], "phi": [[0, 1], [0, 0.5]], "gamma": [1.0, 0.0]}
    body = {"task": "simulated", "subject": subject}
    answer = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert answer.status_code == 422 and "lam" in answer.text
    assert client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json() == []


def test_a_trajectory_whose_time_goes_back_is_refused(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    reach = {
        "iteration": 1,
        "score": 100.0,
        "trajectory": {"t": [0.0, 0.5, 0.4], "hand": [[0, 0, 0], [0, 0, 0.1], [0, 0, 0.2]]},
    }
    answer = client.post(f"/api/sessions/{session_id}/reaches", json=reach, headers=device)
    assert answer.status_code == 422 and "never decrease" in answer.text
