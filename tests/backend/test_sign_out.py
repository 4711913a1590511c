"""Signing out ends that token and closes its sockets; a password reset, a deactivation and a
reactivation end every token and socket of the clinician; in every process (two processes
over one PostgreSQL database), a reissued device token too."""

import json
from pathlib import Path

import pytest
from starlette.websockets import WebSocketDisconnect
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from backend.contracts import CloseCode
from tests.helpers import connected_session, sign_in

NURSE = {"email": "nurse@clinic.example", "password": "a long nurse password", "display_name": "N"}


def nurse(client, auth) -> int:
    answer = client.post("/api/clinicians", json=NURSE, headers=auth)
    assert answer.status_code == 201, answer.text
    return answer.json()["id"]


def refused_code(client, headers) -> str | None:
    answer = client.get("/api/auth/me", headers=headers)
    return None if answer.status_code == 200 else answer.json()["code"]


def assert_closed_as_revoked(ws) -> None:
    with pytest.raises(WebSocketDisconnect) as closed:
        ws.receive_json()
    assert closed.value.code == CloseCode.not_signed_in


def test_signing_out_ends_that_token_and_closes_its_socket(client, auth, patient):
    session_id, _ = connected_session(client, auth, patient)
    other = sign_in(client)
    with client.websocket_connect(f"/api/sessions/{session_id}/events", headers=auth) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        assert client.post("/api/auth/sign-out", headers=auth).status_code == 204
        assert_closed_as_revoked(ws)
    assert refused_code(client, auth) == "signed-out"
    assert client.post("/api/auth/sign-out", headers=auth).status_code == 401
    assert refused_code(client, other) is None  # the clinician's other sign-in goes on


@pytest.mark.parametrize(
    "end",
    [
        lambda client, auth, nurse_id: client.post(
            f"/api/clinicians/{nurse_id}/password", json={"password": "x" * 12}, headers=auth
        ),
        lambda client, auth, nurse_id: client.patch(
            f"/api/clinicians/{nurse_id}", json={"active": False}, headers=auth
        ),
    ],
    ids=["password-reset", "deactivated"],
)
def test_ending_a_clinicians_sign_ins_ends_every_token_and_socket(client, auth, patient, end):
    nurse_id = nurse(client, auth)
    tokens = [sign_in(client, NURSE["email"], NURSE["password"]) for _ in range(2)]
    session_id, _ = connected_session(client, auth, patient)
    with client.websocket_connect(f"/api/sessions/{session_id}/events", headers=tokens[0]) as ws:
        assert ws.receive_json()["type"] == "snapshot"
        assert end(client, auth, nurse_id).status_code in (200, 204)
        assert_closed_as_revoked(ws)
    assert [refused_code(client, t) for t in tokens] != [None, None]
    reactivated = client.patch(f"/api/clinicians/{nurse_id}", json={"active": True}, headers=auth)
    assert reactivated.status_code == 200
    assert [refused_code(client, t) for t in tokens] == ["signed-out", "signed-out"]
    assert refused_code(client, auth) is None  # the admin's own sign-in is untouched


def test_the_dashboards_sign_out_calls_the_server():
    api = (Path(__file__).parents[2] / "frontend_static" / "api.js").read_text()
    assert '"/api/auth/sign-out"' in api


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def closed_code(socket) -> int:
    with pytest.raises(ConnectionClosed) as closed:
        while True:
            socket.recv(timeout=15)
    return closed.value.rcvd.code


def test_revocations_cross_processes(two_servers):
    first, second = two_servers
    clinic = first.clinic()
    session_id, device_token = clinic.connected_session("REVOKE-1", 20)
    clinic.call("POST", "/api/clinicians", json=NURSE)
    nurse_id = next(
        c["id"] for c in clinic.call("GET", "/api/clinicians") if c["email"] == NURSE["email"]
    )
    ws_url = second.url.replace("http", "ws") + f"/api/sessions/{session_id}"

    def nurse_token() -> str:
        form = {"username": NURSE["email"], "password": NURSE["password"]}
        return clinic.call("POST", "/api/auth/token", data=form)["access_token"]

    # Signed out on the first process: the socket on the second closes.
    token = nurse_token()
    with connect(f"{ws_url}/events", additional_headers=bearer(token)) as dashboard:
        assert json.loads(dashboard.recv(timeout=15))["type"] == "snapshot"
        assert clinic.http.post("/api/auth/sign-out", headers=bearer(token)).status_code == 204
        assert closed_code(dashboard) == CloseCode.not_signed_in

    # Deactivated on the first: the second closes the nurse's socket.
    token = nurse_token()
    with connect(f"{ws_url}/events", additional_headers=bearer(token)) as dashboard:
        assert json.loads(dashboard.recv(timeout=15))["type"] == "snapshot"
        clinic.call("PATCH", f"/api/clinicians/{nurse_id}", json={"active": False})
        assert closed_code(dashboard) == CloseCode.not_signed_in

    # A device token reissued on the first: the old token's socket on the second closes.
    with connect(f"{ws_url}/task", additional_headers=bearer(device_token)) as device:
        assert json.loads(device.recv(timeout=15))["iteration"] == 1
        clinic.call("POST", f"/api/sessions/{session_id}/device-token")
        assert closed_code(device) == CloseCode.not_signed_in
    clinic.close()
