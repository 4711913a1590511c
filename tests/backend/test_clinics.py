"""Clinics kept apart through the API, on SQLite and PostgreSQL: another clinic's
patient, session or export is a 404 exactly like one that does not exist, and asking
changes nothing."""

import argparse

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from backend import clinic
from backend.app import create_app
from backend.contracts import CloseCode
from tests.helpers import connected_session, rows, sign_in

SOUTH_ADMIN, SOUTH_PASSWORD = "admin@south.example", "south password"


def add_clinic(settings, monkeypatch, name: str, email: str) -> None:
    """What a deployment runs: `synergyfit clinic add NAME --admin-email EMAIL`."""
    parser = argparse.ArgumentParser()
    clinic.add_arguments(parser)
    monkeypatch.setenv("SYNERGYFIT_ADMIN_PASSWORD", SOUTH_PASSWORD)
    args = parser.parse_args(
        ["add", name, "--admin-email", email, "--database-url", settings.database_url]
    )
    assert args.handler(args) == 0


def test_each_clinic_is_told_its_own_name(client, settings, monkeypatch):
    add_clinic(settings, monkeypatch, "South clinic", SOUTH_ADMIN)
    south = sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD)
    assert client.get("/api/clinic", headers=south).json()["name"] == "South clinic"
    assert client.get("/api/clinic", headers=sign_in(client)).json()["name"] != "South clinic"


def test_a_clinician_sees_only_their_clinics_patients(any_database, monkeypatch):
    with TestClient(create_app(any_database)) as client:
        north = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=north).json()
        session_id, device = connected_session(client, north, patient)
        client.post(
            f"/api/sessions/{session_id}/reaches",
            json={"iteration": 1, "score": 99.0},
            headers=device,
        )
        north_clinician = client.get("/api/auth/me", headers=north).json()
        add_clinic(any_database, monkeypatch, "South clinic", SOUTH_ADMIN)
        south = sign_in(client, SOUTH_ADMIN, SOUTH_PASSWORD)

        before = rows(any_database.database_url)
        p, s = patient["id"], session_id
        hidden = [
            ("GET", f"/api/patients/{p}"),
            ("PATCH", f"/api/patients/{p}"),
            ("POST", f"/api/patients/{p}/archive"),
            ("POST", f"/api/patients/{p}/restore"),
            ("GET", f"/api/patients/{p}/sessions"),
            ("POST", f"/api/patients/{p}/sessions"),
            ("GET", f"/api/patients/{p}/report.pdf"),
            ("GET", f"/api/patients/{p}/fhir"),
            ("GET", f"/api/sessions/{s}/fhir"),
            ("GET", f"/api/sessions/{s}"),
            ("GET", f"/api/sessions/{s}/iterations"),
            ("GET", f"/api/sessions/{s}/export.csv"),
            ("GET", f"/api/sessions/{s}/export.json"),
            ("GET", f"/api/sessions/{s}/report.pdf"),
            ("GET", f"/api/sessions/{s}/view"),
            ("POST", f"/api/sessions/{s}/replay-link"),
            ("POST", f"/api/sessions/{s}/pause"),
            ("POST", f"/api/sessions/{s}/stop"),
            ("POST", f"/api/sessions/{s}/device-token"),
            ("POST", f"/api/sessions/{s}/hold"),
            ("POST", f"/api/sessions/{s}/release"),
            ("POST", f"/api/sessions/{s}/accept"),
            ("POST", f"/api/sessions/{s}/reject"),
            ("POST", f"/api/sessions/{s}/notes"),
            ("GET", f"/api/sessions/{s}/notes"),
            ("POST", f"/api/sessions/{s}/archive"),
            ("POST", f"/api/sessions/{s}/restore"),
            ("PATCH", f"/api/clinicians/{north_clinician['id']}"),
            ("POST", f"/api/clinicians/{north_clinician['id']}/password"),
        ]
        answers = []
        for method, path in hidden:
            body = {
                "sessions": {"task": "connected"},
                "notes": {"text": "seen"},
                "password": {"password": "a long password"},
            }.get(path.rsplit("/", 1)[1], {})
            answers.append(
                client.request(
                    method, path, headers=south, **({"json": body} if method != "GET" else {})
                ).status_code
            )
        assert answers == [404] * len(hidden)
        missing = client.get("/api/sessions/999999", headers=south).json()["detail"]
        assert client.get(f"/api/sessions/{s}", headers=south).json()["detail"] == missing.replace(
            "999999", str(s)
        )
        with client.websocket_connect(f"/api/sessions/{s}/events", headers=south) as ws:
            assert ws.receive_json()["status"] == 404
            with pytest.raises(WebSocketDisconnect) as closed:
                ws.receive_json()
        assert closed.value.code == CloseCode.not_found
        assert client.get("/api/patients", headers=south).json() == []
        assert client.get("/api/patients?include_archived=true", headers=south).json() == []
        assert rows(any_database.database_url) == before

        theirs = client.post("/api/patients", json={"code": "P-001"}, headers=south)
        assert theirs.status_code == 201  # codes are unique within a clinic only
        body = {
            "email": "dr@south.example",
            "display_name": "Dr South",
            "password": "a long password",
        }
        colleague = client.post("/api/clinicians", json=body, headers=south).json()
        assert (
            colleague["clinic_id"] == client.get("/api/auth/me", headers=south).json()["clinic_id"]
        )
        assert colleague["clinic_id"] != north_clinician["clinic_id"]
        assert [x["id"] for x in client.get("/api/patients", headers=north).json()] == [p]
        assert client.get(f"/api/sessions/{s}/iterations", headers=north).json()[0]["score"] == 99.0
