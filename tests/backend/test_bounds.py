"""Bounded answers and inputs: every list in pages that follow a cursor, a bounded number of
notes per session, a task socket closed once it keeps sending refused messages."""

import pytest
from starlette.websockets import WebSocketDisconnect

from storage.results import MAX_NOTES
from tests.helpers import connected_session


def every_page(client, auth, path: str, limit: int) -> tuple[list[dict], int]:
    """Every item of a list, `limit` a page, following ``Next-Cursor``; and the pages read."""
    items, cursor, pages = [], None, 0
    while True:
        params = {"limit": limit} | ({"cursor": cursor} if cursor is not None else {})
        answer = client.get(path, params=params, headers=auth)
        assert answer.status_code == 200, answer.text
        assert len(answer.json()) <= limit
        items += answer.json()
        pages += 1
        cursor = answer.headers.get("Next-Cursor")
        if cursor is None:
            return items, pages


def test_patients_sessions_iterations_and_audit_come_in_pages(client, auth, patient):
    for k in range(6):
        client.post("/api/patients", json={"code": f"Q-{k:03d}"}, headers=auth)
    patients, pages = every_page(client, auth, "/api/patients", 3)
    assert [p["code"] for p in patients] == ["P-001"] + [f"Q-{k:03d}" for k in range(6)]
    assert pages == 3

    for _ in range(4):  # created, not started: a patient has one live session at most
        body = {"task": "connected"}
        client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    session_id, device = connected_session(client, auth, patient)
    sessions, _ = every_page(client, auth, f"/api/patients/{patient['id']}/sessions", 2)
    ids = [s["id"] for s in sessions]
    assert ids == sorted(ids, reverse=True) and len(ids) == 5 and session_id in ids

    for index in range(1, 6):
        reach = {"iteration": index, "score": 100.0}
        client.post(f"/api/sessions/{session_id}/reaches", json=reach, headers=device)
    rows, pages = every_page(client, auth, f"/api/sessions/{session_id}/iterations", 2)
    assert [r["index"] for r in rows] == [1, 2, 3, 4, 5] and pages == 3

    entries, _ = every_page(client, auth, "/api/audit", 4)
    everything = client.get("/api/audit", params={"limit": 1000}, headers=auth).json()
    assert entries == everything and len(entries) > 8


@pytest.mark.parametrize(
    ("path", "too_many"),
    [
        ("/api/patients", 501),
        ("/api/patients/1/sessions", 201),
        ("/api/audit", 1001),
    ],
)
def test_a_page_larger_than_documented_is_refused(client, auth, patient, path, too_many):
    answer = client.get(path, params={"limit": too_many}, headers=auth)
    assert answer.status_code == 422 and answer.json()["code"] == "invalid-input"


def test_a_session_holds_a_bounded_number_of_notes(client, auth, patient):
    session_id, _ = connected_session(client, auth, patient)
    url = f"/api/sessions/{session_id}/notes"
    for k in range(MAX_NOTES):
        assert client.post(url, json={"text": f"note {k}"}, headers=auth).status_code == 201
    refused = client.post(url, json={"text": "one more"}, headers=auth)
    assert refused.status_code == 409 and refused.json()["code"] == "too-many-notes"
    assert len(client.get(url, headers=auth).json()) == MAX_NOTES


def test_a_task_socket_that_keeps_sending_refused_messages_is_closed(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    answered = 0
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        assert ws.receive_json()["iteration"] == 1
        with pytest.raises(WebSocketDisconnect) as closed:
            for _ in range(200):
                ws.send_text("not json")
                assert ws.receive_json()["status"] == 422
                answered += 1
    assert closed.value.code == 1008
    assert 20 <= answered < 40
