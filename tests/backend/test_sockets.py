"""The WebSockets: tokens in headers or a subprotocol, never the URL; hostile
messages answered, not dropped; revoking a token or an account closes its sockets at once."""

import pytest
from starlette.websockets import WebSocketDisconnect

from backend.contracts import CloseCode
from tests.helpers import connected_session, sign_in

BAD_MESSAGES = [
    '{"iteration": true, "score": 100}',
    '{"iteration": 1, "score": "120"}',
    '{"iteration": 2147483648, "score": 100}',
    '{"iteration": 9223372036854775807, "score": 100}',
    '{"iteration": 1e30, "score": 100}',
    '{"iteration": 1, "score": NaN}',
    '{"iteration": 1, "score": 100, "trajectory": {"t": [0, 6000], "hand": [[0,0,0],[0,0,0]]}}',
    "not json",
    "",
    "\x00",
    "[1, 2]",
]


def iterations(client, auth, session_id) -> list[int]:
    rows = client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json()
    return [row["index"] for row in rows]


def test_hostile_messages_are_answered_and_the_socket_stays_open(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        assert ws.receive_json()["iteration"] == 1
        for message in BAD_MESSAGES:
            ws.send_text(message)
            error = ws.receive_json()
            assert (error["type"], error["status"]) == ("error", 422), message
        ws.send_bytes(b'{"iteration": 1, "score": 100}')  # a binary frame is not a message
        assert ws.receive_json()["status"] == 422
        ws.send_json({"iteration": 1, "score": 100.0})
        assert ws.receive_json()["iteration"] == 2
    assert iterations(client, auth, session_id) == [1]


@pytest.mark.parametrize("socket", ["task", "events"])
def test_a_token_in_the_url_is_not_accepted(client, auth, patient, socket):
    session_id, device = connected_session(client, auth, patient)
    token = (device if socket == "task" else auth)["Authorization"].split()[1]
    with client.websocket_connect(f"/api/sessions/{session_id}/{socket}?token={token}") as ws:
        assert ws.receive_json()["status"] == 401
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_json()
    assert closed.value.code == CloseCode.not_signed_in


def test_a_device_token_subprotocol_works_like_the_header(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    token = device["Authorization"].split()[1]
    protocols = ["synergyfit", f"bearer.{token}"]
    with client.websocket_connect(f"/api/sessions/{session_id}/task", subprotocols=protocols) as ws:
        assert ws.accepted_subprotocol == "synergyfit"
        assert ws.receive_json()["iteration"] == 1


def test_a_new_device_token_closes_the_old_tokens_socket_at_once(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        assert ws.receive_json()["iteration"] == 1
        client.post(f"/api/sessions/{session_id}/device-token", headers=auth)
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_json()
        assert closed.value.code == CloseCode.not_signed_in
    reach = {"iteration": 1, "score": 100.0}
    old = client.post(f"/api/sessions/{session_id}/reaches", json=reach, headers=device)
    assert old.status_code == 401
    assert iterations(client, auth, session_id) == []


def test_deactivating_a_clinician_closes_their_live_stream_at_once(client, auth, patient):
    session_id, device = connected_session(client, auth, patient)
    body = {"email": "dr@clinic.example", "display_name": "Dr Who", "password": "a long password"}
    colleague = client.post("/api/clinicians", json=body, headers=auth).json()
    theirs = sign_in(client, body["email"], body["password"])
    with client.websocket_connect(f"/api/sessions/{session_id}/events", headers=theirs) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        client.patch(f"/api/clinicians/{colleague['id']}", json={"active": False}, headers=auth)
        client.post(
            f"/api/sessions/{session_id}/reaches",
            json={"iteration": 1, "score": 100.0},
            headers=device,
        )
        with pytest.raises(WebSocketDisconnect) as closed:
            while True:  # at most the iteration published before the close arrived
                assert ws.receive_json()["type"] in ("iteration", "session")
        assert closed.value.code == CloseCode.not_signed_in
    assert client.get("/api/patients", headers=theirs).status_code == 401
