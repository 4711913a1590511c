"""Security headers on every response, ``no-store`` on the API's, and the database file and
signing key readable by the service's user only."""

import stat

import pytest

from backend.app import create_app
from backend.settings import Settings

EVERY_RESPONSE = {
    "x-content-type-options": "nosniff",
    "x-frame-options": "DENY",
    "referrer-policy": "no-referrer",
}


@pytest.mark.parametrize(
    "path", ["/", "/app.js", "/api/health", "/api/patients", "/api/sessions/1", "/nowhere"]
)
def test_every_response_carries_the_security_headers(client, auth, patient, path):
    answer = client.get(path, headers=auth)
    for name, value in EVERY_RESPONSE.items():
        assert answer.headers[name] == value
    policy = answer.headers["content-security-policy"]
    assert "default-src 'self'" in policy and "frame-ancestors 'none'" in policy
    assert ("no-store" in answer.headers.get("cache-control", "")) == path.startswith("/api/")


def test_exports_are_not_cached(client, auth, patient):
    session = client.post(
        f"/api/patients/{patient['id']}/sessions", json={"task": "connected"}, headers=auth
    ).json()
    export = client.get(f"/api/sessions/{session['id']}/export.csv", headers=auth)
    assert export.status_code == 200 and export.headers["cache-control"] == "no-store"


def test_the_database_file_and_the_signing_key_are_private(tmp_path):
    from fastapi.testclient import TestClient

    settings = Settings(
        database_url=f"sqlite:///{tmp_path / 'data' / 'synergyfit.db'}", data_dir=tmp_path / "data"
    )
    with TestClient(create_app(settings)):  # running: the WAL file exists
        settings.signing_key()
        for name in ("synergyfit.db", "synergyfit.db-wal", "secret_key"):
            mode = stat.S_IMODE((tmp_path / "data" / name).stat().st_mode)
            assert mode == 0o600, (name, oct(mode))
        assert stat.S_IMODE((tmp_path / "data").stat().st_mode) == 0o700
