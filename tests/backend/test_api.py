"""The public API on a real SQLite file, through the app's own lifespan."""

import time

import pytest

from personalizer import registry
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, connected_session, session_in, sign_in


def test_health_needs_no_sign_in(client):
    assert client.get("/api/health").json() == {"status": "ok"}


def test_sign_in_wrong_password_then_rate_limited(client, settings):
    for _ in range(settings.sign_in_attempts):
        r = client.post("/api/auth/token", data={"username": ADMIN_EMAIL, "password": "wrong"})
        assert r.status_code == 401 and r.json()["code"] == "wrong-credentials"
    r = client.post(
        "/api/auth/token",
        data={"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD},
    )
    assert r.status_code == 429 and r.json()["code"] == "too-many-sign-ins"
    assert r.json()["retry_after_s"] == int(r.headers["Retry-After"]) > 0


def test_patients_round_trip(client, auth, patient):
    assert patient["code"] == "P-001" and patient["personalized_theta"] is None
    assert client.get("/api/patients", headers=auth).json() == [patient]
    changed = client.patch(
        f"/api/patients/{patient['id']}", json={"notes": "left side"}, headers=auth
    )
    assert changed.status_code == 200 and changed.json()["notes"] == "left side"
    duplicate = client.post("/api/patients", json={"code": "P-001"}, headers=auth)
    assert duplicate.status_code == 409 and duplicate.json()["code"] == "already-exists"
    assert "P-001" in duplicate.json()["detail"]


def test_admins_create_clinicians_and_clinicians_cannot(client, auth):
    body = {"email": "dr@clinic.example", "display_name": "Dr Who", "password": "a long password"}
    assert client.post("/api/clinicians", json=body, headers=auth).status_code == 201
    clinician = sign_in(client, "dr@clinic.example", "a long password")
    other = {**body, "email": "other@clinic.example"}
    refused = client.post("/api/clinicians", json=other, headers=clinician)
    assert refused.status_code == 403 and refused.json()["code"] == "admin-only"


def test_simulated_session_runs_to_the_end_with_a_result_for_the_clinician(client, auth, patient):
    body = {
        "task": "simulated",
        "subject": "B",
        "seed": 4,
        "speed": 1000,
        "iterations": 40,
        "stop_when_confident": False,
    }
    created = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert created.status_code == 201
    session = created.json()
    assert session["state"] == "created" and session["iteration"] == 1
    assert session["personalizer"] == registry.DEFAULT and session["subject"]["name"] == "B"
    client.post(f"/api/sessions/{session['id']}/start", headers=auth)
    done = session_in(client, auth, session["id"], "finished")
    rows = client.get(f"/api/sessions/{session['id']}/iterations", headers=auth).json()
    assert [r["index"] for r in rows] == list(range(1, 41))
    assert all(0.8 <= r["theta"] <= 2.4 for r in rows)
    assert done["end_reason"] == "planned" and done["accepted"] is None
    assert done["result"]["theta"] == pytest.approx(rows[-1]["theta_hat"])
    assert done["result"]["verdict"] in ("converged", "not-converged", "not-found")
    assert done["converged"] == (done["result"]["verdict"] == "converged")
    assert done["personalized_theta"] is None  # not the patient's until a clinician accepts
    again = client.get(f"/api/patients/{patient['id']}", headers=auth).json()
    assert again["personalized_theta"] is None


def test_lifecycle_in_the_wrong_state_is_409_with_the_state(client, auth, patient):
    session_id = client.post(
        f"/api/patients/{patient['id']}/sessions", json={"task": "connected"}, headers=auth
    ).json()["id"]
    r = client.post(f"/api/sessions/{session_id}/pause", headers=auth)
    assert r.status_code == 409 and r.json()["code"] == "wrong-state"
    assert r.json()["state"] == "created"
    for action, state in (
        ("start", "running"),
        ("pause", "paused"),
        ("resume", "running"),
        ("stop", "stopped"),
    ):
        r = client.post(f"/api/sessions/{session_id}/{action}", headers=auth)
        assert r.status_code == 200 and r.json()["state"] == state
    r = client.post(f"/api/sessions/{session_id}/resume", headers=auth)
    assert r.status_code == 409 and r.json()["state"] == "stopped"


def test_connected_reaches_are_exactly_once(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    url = f"/api/sessions/{session_id}/reaches"
    start = client.get(f"{url}/next", headers=device).json()
    assert start["iteration"] == 1 and start["state"] == "running"
    first = client.post(url, json={"iteration": 1, "score": 120.0}, headers=device)
    assert first.status_code == 200 and first.json()["iteration"] == 2
    again = client.post(url, json={"iteration": 1, "score": 55.0}, headers=device)
    assert again.json() == first.json()  # the same answer, nothing written
    ahead = client.post(url, json={"iteration": 5, "score": 120.0}, headers=device)
    assert ahead.status_code == 409 and ahead.json()["expected_iteration"] == 2
    second = client.post(
        url, json={"iteration": 2, "end_error_cm": 1.5, "reach_time_s": 1.2}, headers=device
    )
    assert second.json()["iteration"] == 3
    late = client.post(url, json={"iteration": 1, "score": 55.0}, headers=device)
    assert late.json() == first.json()  # as it was told, once reach 2 was made at that θ
    rows = client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json()
    assert [(r["index"], r["score"]) for r in rows] == [
        (1, 120.0),
        (2, pytest.approx(25 / 1.5**2 + 16.67 * 3 / 1.2)),
    ]


def test_a_reach_over_3_s_is_discarded_and_repeated_at_the_same_theta(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    url = f"/api/sessions/{session_id}/reaches"
    theta = client.get(f"/api/sessions/{session_id}", headers=auth).json()["theta"]
    slow = client.post(
        url, json={"iteration": 1, "end_error_cm": 1.0, "reach_time_s": 3.2}, headers=device
    ).json()
    assert slow["iteration"] == 2 and slow["theta"] == theta
    row = client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json()[0]
    assert row["discarded"] and row["score"] is None


def test_paused_session_refuses_reaches_with_the_reason(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    client.post(f"/api/sessions/{session_id}/pause", headers=auth)
    r = client.post(
        f"/api/sessions/{session_id}/reaches", json={"iteration": 1, "score": 99.0}, headers=device
    )
    assert r.status_code == 409 and r.json()["state"] == "paused"
    assert "paused" in r.json()["detail"]


def test_connected_session_finishes_after_its_planned_reaches(client, auth, patient):
    session_id, device = connected_session(client, auth, patient, iterations=12)
    answer = {"iteration": 1}
    for _ in range(12):
        answer = client.post(
            f"/api/sessions/{session_id}/reaches",
            json={"iteration": answer["iteration"], "score": 100.0},
            headers=device,
        ).json()
    assert answer["state"] == "finished" and answer["iteration"] == 13
    assert client.get(f"/api/sessions/{session_id}", headers=auth).json()["state"] == "finished"


def test_task_websocket_sends_theta_on_connect_and_answers_each_reach(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        hello = ws.receive_json()
        assert hello["type"] == "next" and hello["iteration"] == 1
        ws.send_json({"iteration": 1, "score": 101.0})
        assert ws.receive_json()["iteration"] == 2
        ws.send_text('{"iteration": 2, "score": NaN}')
        error = ws.receive_json()
        assert error["type"] == "error" and error["status"] == 422
        ws.send_json({"iteration": 2, "score": 90.0})
        assert ws.receive_json()["iteration"] == 3


def test_event_stream_snapshot_then_live_iterations_with_no_gap(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    url = f"/api/sessions/{session_id}/reaches"
    client.post(url, json={"iteration": 1, "score": 100.0}, headers=device)
    token = auth["Authorization"].split()[1]
    protocols = ["synergyfit", f"bearer.{token}"]  # how a browser sends it
    with client.websocket_connect(
        f"/api/sessions/{session_id}/events", subprotocols=protocols
    ) as ws:
        assert ws.accepted_subprotocol == "synergyfit"
        snapshot = ws.receive_json()
        assert snapshot["type"] == "snapshot" and [i["index"] for i in snapshot["iterations"]] == [
            1
        ]
        client.post(url, json={"iteration": 2, "score": 100.0}, headers=device)
        event = ws.receive_json()
        assert event["type"] == "iteration" and event["iteration"]["index"] == 2
        assert event["session"]["iteration"] == 3
    with client.websocket_connect(f"/api/sessions/{session_id}/events?since=1", headers=auth) as ws:
        assert [i["index"] for i in ws.receive_json()["iterations"]] == [2]


def test_a_cleanly_stopped_service_hands_its_simulated_session_to_the_next(settings, tmp_path):
    from fastapi.testclient import TestClient

    from backend.app import create_app

    body = {"task": "simulated", "subject": "A", "seed": 9, "speed": 200, "iterations": 30}
    with TestClient(create_app(settings)) as first:
        auth = sign_in(first)
        patient = first.post("/api/patients", json={"code": "R-1"}, headers=auth).json()
        session = first.post(
            f"/api/patients/{patient['id']}/sessions", json=body, headers=auth
        ).json()
        first.post(f"/api/sessions/{session['id']}/start", headers=auth)
        while first.get(f"/api/sessions/{session['id']}", headers=auth).json()["iteration"] < 8:
            time.sleep(0.01)
    # a clean shutdown handed it over (it did not pause it): the next process drives it on
    # from the stored state, with nobody resuming it
    with TestClient(create_app(settings)) as second:
        auth = sign_in(second)
        handed = second.get(f"/api/sessions/{session['id']}", headers=auth).json()
        assert handed["state"] in ("running", "finished") and handed["iteration"] >= 8
        session_in(second, auth, session["id"], "finished")
        resumed = [
            r["theta"]
            for r in second.get(f"/api/sessions/{session['id']}/iterations", headers=auth).json()
        ]
        other = second.post(
            f"/api/patients/{patient['id']}/sessions",
            json={**body, "start_theta": 1.0},
            headers=auth,
        ).json()
        second.post(f"/api/sessions/{other['id']}/start", headers=auth)
        session_in(second, auth, other["id"], "finished")
        straight = [
            r["theta"]
            for r in second.get(f"/api/sessions/{other['id']}/iterations", headers=auth).json()
        ]
    assert resumed == straight  # the θ sequence of an uninterrupted run with the same seed
