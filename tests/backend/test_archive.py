"""Archiving and restoring patients and sessions against a real `synergyfit serve`:
out of the usual lists, every record kept, never while live, audited, behind the clinic
walls; every refusal a 4xx that changes nothing."""

import os
import subprocess

import httpx

from backend.local.localserver import synergyfit_command
from tests.helpers import rows

SOUTH_ADMIN, SOUTH_PASSWORD = "admin@south.example", "south password"
ARCHIVING = {"archive-patient", "restore-patient", "archive-session", "restore-session"}


def finished_session(clinic, patient_id: int) -> int:
    """A connected session of one reach, made to the end."""
    body = {"task": "connected", "iterations": 1}
    session = clinic.call("POST", f"/api/patients/{patient_id}/sessions", json=body)["id"]
    clinic.call("POST", f"/api/sessions/{session}/start")
    token = clinic.call("POST", f"/api/sessions/{session}/device-token")["token"]
    answer = httpx.post(
        f"{clinic.http.base_url}/api/sessions/{session}/reaches",
        json={"iteration": 1, "score": 90.0},
        headers={"Authorization": f"Bearer {token}"},
    )
    assert answer.json()["state"] == "finished", answer.text
    return session


def refused(clinic, server, method: str, path: str, status: int, code: str | None = None) -> dict:
    """The answer to a request that must change nothing."""
    before = rows(server.database_url)
    answer = clinic.http.request(method, path)
    assert answer.status_code == status, answer.text
    if code is not None:
        assert answer.json()["code"] == code, answer.text
    assert rows(server.database_url) == before
    return answer.json()


def ids(clinic, path: str, **params) -> list[int]:
    return [x["id"] for x in clinic.call("GET", path, params=params)]


def test_archive_and_restore_a_session_and_a_patient(live_server):
    clinic = live_server.clinic()
    patient = clinic.call("POST", "/api/patients", json={"code": "P-ARCH"})["id"]
    other = clinic.call("POST", "/api/patients", json={"code": "P-KEEP"})["id"]
    done = finished_session(clinic, patient)
    body = {"task": "connected", "iterations": 5}
    running = clinic.call("POST", f"/api/patients/{patient}/sessions", json=body)["id"]
    clinic.call("POST", f"/api/sessions/{running}/start")
    sessions = f"/api/patients/{patient}/sessions"
    iterations = clinic.iterations(done)

    # live: refused, with what to do
    answer = refused(clinic, live_server, "POST", f"/api/sessions/{running}/archive", 409)
    assert (answer["code"], answer["state"]) == ("wrong-state", "running")
    assert "stop it first" in answer["detail"]
    answer = refused(clinic, live_server, "POST", f"/api/patients/{patient}/archive", 409)
    assert (answer["code"], answer["other_session_id"]) == ("session-live", running)
    clinic.call("POST", f"/api/sessions/{running}/pause")
    refused(clinic, live_server, "POST", f"/api/sessions/{running}/archive", 409, "wrong-state")

    # an ended session: out of the list, kept, back again
    archived = clinic.call("POST", f"/api/sessions/{done}/archive")
    assert archived["archived_at"] is not None and archived["state"] == "finished"
    assert ids(clinic, sessions) == [running]
    assert ids(clinic, sessions, include_archived="true") == [running, done]
    assert clinic.session(done)["archived_at"] == archived["archived_at"]
    assert clinic.iterations(done) == iterations
    refused(clinic, live_server, "POST", f"/api/sessions/{done}/archive", 409, "archived")
    assert clinic.call("POST", f"/api/sessions/{done}/restore")["archived_at"] is None
    assert ids(clinic, sessions) == [running, done]
    refused(clinic, live_server, "POST", f"/api/sessions/{done}/restore", 409, "not-archived")

    # a patient, once their session has stopped: out of the list, no new session until restored
    clinic.call("POST", f"/api/sessions/{running}/stop")
    waiting = clinic.call("POST", sessions, json=body)["id"]
    clinic.call("POST", f"/api/sessions/{waiting}/archive")
    assert clinic.call("POST", f"/api/patients/{patient}/archive")["archived_at"] is not None
    assert ids(clinic, "/api/patients") == [other]
    assert ids(clinic, "/api/patients", include_archived="true") == [patient, other]
    assert clinic.call("GET", f"/api/patients/{patient}")["code"] == "P-ARCH"
    assert ids(clinic, sessions) == [running, done]  # their sessions stay as they were
    before = rows(live_server.database_url)
    answer = clinic.http.post(sessions, json=body)
    assert (answer.status_code, answer.json()["code"]) == (409, "archived")
    assert rows(live_server.database_url) == before
    clinic.call("POST", f"/api/sessions/{waiting}/restore")
    answer = refused(clinic, live_server, "POST", f"/api/sessions/{waiting}/start", 409)
    assert answer["code"] == "archived" and "restore it" in answer["detail"]
    refused(clinic, live_server, "POST", f"/api/patients/{patient}/archive", 409, "archived")
    assert clinic.call("POST", f"/api/patients/{patient}/restore")["archived_at"] is None
    assert ids(clinic, "/api/patients") == [patient, other]
    refused(clinic, live_server, "POST", f"/api/patients/{patient}/restore", 409, "not-archived")
    assert clinic.call("POST", f"/api/sessions/{waiting}/start")["state"] == "running"

    audited = clinic.call("GET", "/api/audit", params={"patient_id": patient})[::-1]
    assert [(e["action"], e["session_id"]) for e in audited if e["action"] in ARCHIVING] == [
        ("archive-session", done),
        ("restore-session", done),
        ("archive-session", waiting),
        ("archive-patient", None),
        ("restore-session", waiting),
        ("restore-patient", None),
    ]
    me = clinic.call("GET", "/api/auth/me")["id"]
    assert {e["clinician_id"] for e in audited if e["action"] in ARCHIVING} == {me}


def test_archive_refuses_bad_input_and_other_clinics(live_server):
    clinic = live_server.clinic()
    patient = clinic.call("POST", "/api/patients", json={"code": "P-WALL"})["id"]
    session = finished_session(clinic, patient)
    for kind, key in (("patients", patient), ("sessions", session)):
        for action in ("archive", "restore"):
            refused(clinic, live_server, "POST", f"/api/{kind}/0/{action}", 422, "invalid-input")
            refused(clinic, live_server, "POST", f"/api/{kind}/{2**31}/{action}", 422)
            refused(clinic, live_server, "POST", f"/api/{kind}/999999/{action}", 404, "not-found")
            before = rows(live_server.database_url)
            anonymous = httpx.post(f"{live_server.url}/api/{kind}/{key}/{action}")
            assert anonymous.status_code == 401 and rows(live_server.database_url) == before
    refused(clinic, live_server, "GET", "/api/patients?include_archived=perhaps", 422)
    refused(clinic, live_server, "GET", f"/api/patients/{patient}/sessions?include_archived=", 422)

    # another clinic's admin: a 404 exactly like a missing record, and nothing changes
    env = {**os.environ, "SYNERGYFIT_ADMIN_PASSWORD": SOUTH_PASSWORD}
    add = ["clinic", "add", "South", "--admin-email", SOUTH_ADMIN]
    add += ["--database-url", live_server.database_url]
    subprocess.run([*synergyfit_command(), *add], env=env, check=True, capture_output=True)
    south = type(clinic)(live_server.url, SOUTH_ADMIN, SOUTH_PASSWORD)
    clinic.call("POST", f"/api/sessions/{session}/archive")
    for path in (
        f"/api/patients/{patient}/archive",
        f"/api/patients/{patient}/restore",
        f"/api/sessions/{session}/archive",
        f"/api/sessions/{session}/restore",
    ):
        answer = refused(south, live_server, "POST", path, 404, "not-found")
        missing = path.replace(f"/{patient}/", "/999999/").replace(f"/{session}/", "/999999/")
        assert answer["detail"] == south.http.post(missing).json()["detail"].replace(
            "999999", path.split("/")[3]
        )
    assert south.call("GET", "/api/patients", params={"include_archived": "true"}) == []
    assert clinic.session(session)["archived_at"] is not None
