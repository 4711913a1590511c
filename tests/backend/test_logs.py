"""No token in the logs: a whole session on a real `synergyfit serve` at INFO,
every token it issued looked for in what it wrote; zero found."""

import json
import logging
import secrets
import subprocess

import httpx
from websockets.sync.client import connect

from backend.local.localserver import LocalServer
from backend.serve import RedactTokens
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, device_command, device_env, sqlite_copy


def redacted(message: str) -> str:
    record = logging.LogRecord("test", logging.INFO, __file__, 1, message, None, None)
    RedactTokens().filter(record)
    return record.getMessage()


def test_tokens_are_redacted_by_their_shape_wherever_they_are():
    token, key = secrets.token_urlsafe(32), secrets.token_hex(16)
    jwt = "eyJhbGciOiJIUzI1NiJ9.eyJzdWIiOiIxIn0.c2lnbmF0dXJlLW9mLWl0"
    for line in (
        f"GET /api/patients?t={token} HTTP/1.1",
        f"WebSocket /session/12/{key}",
        f"GET /api/sessions/1/{token}/events",
        f"an error quoting {jwt} in passing",
    ):
        assert token not in redacted(line) and key not in redacted(line)
        assert jwt not in redacted(line) and "[redacted]" in redacted(line)
    plain = "POST /api/sessions/12/iterations 200 stop_when_confident python3.11"
    assert redacted(plain) == plain


def test_a_whole_session_writes_no_token_to_the_log(tmp_path, migrated_sqlite):
    sqlite_copy(migrated_sqlite, tmp_path)
    server = LocalServer(tmp_path, log_level="INFO").start()
    try:
        clinic = server.clinic()
        clinician_token = clinic.http.headers["Authorization"].split()[1]
        session_id, replaced = clinic.connected_session("LOG-001", 5)
        device_token = clinic.call("POST", f"/api/sessions/{session_id}/device-token")["token"]
        tokens = [clinician_token, replaced, device_token]
        ws_url = server.url.replace("http", "ws") + f"/api/sessions/{session_id}"

        protocols = ["synergyfit", f"bearer.{clinician_token}"]
        with connect(f"{ws_url}/events", subprotocols=protocols) as dashboard:
            assert json.loads(dashboard.recv())["type"] == "snapshot"
            done = subprocess.run(
                device_command(server, session_id, "--subject", "A", "--seed", "1"),
                env=device_env(device_token),
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert done.returncode == 0, done.stdout[-2000:] + done.stderr
        # A careless client putting tokens in URLs (refused) must not get them logged either.
        for url in (f"{ws_url}/events?token={clinician_token}", f"{ws_url}/task?token={replaced}"):
            with connect(url) as careless:
                assert json.loads(careless.recv())["status"] == 401
        httpx.get(f"{server.url}/api/patients?access_token={clinician_token}")
        httpx.post(
            f"{server.url}/api/auth/token", data={"username": ADMIN_EMAIL, "password": "wrong"}
        )
        second = httpx.post(
            f"{server.url}/api/auth/token",
            data={"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD},
        ).json()["access_token"]
        tokens.append(second)
        clinic.close()
    finally:
        server.stop()
    log = server.log.read_text()
    assert f'"WebSocket /api/sessions/{session_id}/events?token=[redacted]"' in log
    assert "GET /api/patients?access_token=[redacted]" in log
    assert [token for token in tokens if token in log] == []
    assert ADMIN_PASSWORD not in log
    assert "Logging error" not in log
