"""`make run` (``synergyfit serve --demo``): a demo clinician, patient and running session."""

import time

from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from tests.helpers import sign_in


def test_the_demo_prints_its_sign_in_and_has_a_session_to_watch(tmp_path, capsys):
    settings = Settings(
        database_url=f"sqlite:///{tmp_path / 'demo.db'}", data_dir=tmp_path, demo=True, port=8123
    )
    with TestClient(create_app(settings)) as client:
        printed = capsys.readouterr().out
        email, password = (tmp_path / "demo-credentials.txt").read_text().split()
        assert "http://127.0.0.1:8123/" in printed and f"{email} / {password}" in printed
        assert (tmp_path / "demo-credentials.txt").stat().st_mode & 0o077 == 0
        auth = sign_in(client, email, password)
        [patient] = client.get("/api/patients", headers=auth).json()
        [session] = client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json()
        assert session["state"] == "running" and session["task"] == "kinematic"
        deadline = time.monotonic() + 10
        while client.get(f"/api/sessions/{session['id']}", headers=auth).json()["iteration"] < 2:
            assert time.monotonic() < deadline, "the demo session does not move"
            time.sleep(0.1)
    # a second start goes on with the demo: same sign-in, patient and (resumed) session
    with TestClient(create_app(settings)) as client:
        assert f"{email} / {password}" in capsys.readouterr().out
        auth = sign_in(client, email, password)
        assert len(client.get("/api/patients", headers=auth).json()) == 1
        [again] = client.get(f"/api/patients/{patient['id']}/sessions", headers=auth).json()
        assert again["id"] == session["id"] and again["state"] == "running"
