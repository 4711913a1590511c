"""Storage that cannot answer now is a 503 with Retry-After, and the WebSocket closes with
1013 (try again later) instead of dropping; nothing is recorded, and the same reach succeeds
once storage is back. Locks on SQLite and PostgreSQL; a full disk on SQLite. A simulated
session pauses for storage (`storage-unavailable`) and resumes by itself, each reach taken
once; after its retries it stays paused for the clinician."""

import contextlib
import os
import sqlite3
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text
from starlette.websockets import WebSocketDisconnect

import storage
from backend.app import create_app
from backend.contracts import CloseCode
from backend.live import simulations
from tests.helpers import connected_session, missing, session_in, sign_in

REACH = {"iteration": 1, "score": 100.0}


@contextlib.contextmanager
def session_row_locked(database_url: str, session_id: int) -> Iterator[None]:
    """Another writer holding what recording a reach needs: SQLite's write lock, or the
    session's row on PostgreSQL."""
    if database_url.startswith("sqlite"):
        other = sqlite3.connect(database_url.removeprefix("sqlite:///"), isolation_level=None)
        other.execute("BEGIN IMMEDIATE")
        try:
            yield
        finally:
            other.rollback()
            other.close()
        return
    engine = create_engine(database_url)
    try:
        with engine.begin() as other:
            other.execute(
                text("SELECT id FROM fitting_sessions WHERE id = :id FOR UPDATE"),
                {"id": session_id},
            )
            yield
    finally:
        engine.dispose()


def test_a_locked_database_is_a_503_then_the_reach_is_recorded(any_database):
    settings = any_database.model_copy(update={"lock_timeout_s": 0.5})
    with TestClient(create_app(settings)) as client:
        auth = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=auth).json()
        session_id, device = connected_session(client, auth, patient)
        url = f"/api/sessions/{session_id}/reaches"
        with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
            assert ws.receive_json()["iteration"] == 1
            with session_row_locked(settings.database_url, session_id):
                busy = client.post(url, json=REACH, headers=device)
                ws.send_json(REACH)
                error = ws.receive_json()
                with pytest.raises(WebSocketDisconnect) as closed:
                    ws.receive_json()
        assert busy.status_code == 503 and busy.headers["Retry-After"] == "5"
        assert busy.json()["retry_after_s"] == 5 and "try again" in busy.json()["detail"]
        assert (error["type"], error["status"]) == ("error", 503)
        assert closed.value.code == CloseCode.try_again_later
        assert client.get(f"{url[:-8]}/iterations", headers=auth).json() == []
        assert client.post(url, json=REACH, headers=device).json()["iteration"] == 2


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A real 8 MiB file system (tmpfs), unmounted at the end."""
    if os.geteuid() != 0:
        missing("a full disk needs a tmpfs mount, which needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", disk], check=True)
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", disk], check=True)


def fill(disk: Path) -> Path:
    filler = disk / "filler"
    # Unbuffered: a buffered file would keep the bytes that did not fit and fail again when
    # it is closed, outside the suppress.
    with filler.open("wb", buffering=0) as out, contextlib.suppress(OSError):
        while True:
            out.write(b"\0" * 65536)
    return filler


def test_a_full_disk_is_a_503_then_the_reach_is_recorded(settings, small_disk):
    settings = settings.model_copy(
        update={"database_url": f"sqlite:///{small_disk / 'synergyfit.db'}"}
    )
    t = [i / 1000 for i in range(2000)]
    reach = {**REACH, "trajectory": {"t": t, "hand": [[x, 1.1, 0.3] for x in t]}}
    with TestClient(create_app(settings)) as client:
        auth = sign_in(client)
        patient = client.post("/api/patients", json={"code": "P-001"}, headers=auth).json()
        session_id, device = connected_session(client, auth, patient)
        filler = fill(small_disk)
        url = f"/api/sessions/{session_id}/reaches"
        full = client.post(url, json=reach, headers=device)
        filler.unlink()
        assert full.status_code == 503 and full.headers["Retry-After"] == "5", full.text
        assert client.get(f"/api/sessions/{session_id}", headers=auth).json()["iteration"] == 1
        assert client.post(url, json=reach, headers=device).json()["iteration"] == 2


SIMULATED = {"task": "simulated", "subject": "A", "seed": 3, "speed": 40, "iterations": 1000}


def simulated_session(client, auth, code: str = "SIM-1") -> int:
    patient = client.post("/api/patients", json={"code": code}, headers=auth).json()
    body = {**SIMULATED, "stop_when_confident": False}
    session = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert client.post(f"/api/sessions/{session.json()['id']}/start", headers=auth).is_success
    return session.json()["id"]


def reaches_after(client, auth, session_id: int, count: int, timeout_s: float = 20) -> dict:
    """The session once it has more than `count` reaches (fails after `timeout_s`)."""
    deadline = time.monotonic() + timeout_s
    while (session := client.get(f"/api/sessions/{session_id}", headers=auth).json())[
        "iteration"
    ] <= count + 1:
        assert time.monotonic() < deadline, f"no reach after {count} in {timeout_s} s: {session}"
        time.sleep(0.05)
    return session


def service_changes(client, session_id: int) -> list[tuple[str, str | None]]:
    """The session's pauses and resumes in the audit log: (action, reason), oldest first."""
    with client.app.state.open_db() as db:
        entries = storage.audit_log(db, session_id=session_id)
        return [
            (e.action, (e.detail or {}).get("reason"))
            for e in entries
            if e.action in ("pause", "resume")
        ]


def iterations(client, auth, session_id: int) -> list[dict]:
    url = f"/api/sessions/{session_id}/iterations?limit=1000"
    return client.get(url, headers=auth).json()


def as_without_trouble(client, auth, outaged: int) -> None:
    """The session's reaches are those of the same session run without trouble: none lost
    (a gap, or a reach the person made twice), none repeated."""
    client.post(f"/api/sessions/{outaged}/stop", headers=auth)
    got = iterations(client, auth, outaged)
    assert [it["index"] for it in got] == list(range(1, len(got) + 1))
    reference = simulated_session(client, auth, "SIM-REF")
    reaches_after(client, auth, reference, len(got))
    client.post(f"/api/sessions/{reference}/stop", headers=auth)
    expected = iterations(client, auth, reference)[: len(got)]
    assert [(it["theta"], it["score"]) for it in got] == [
        (it["theta"], it["score"]) for it in expected
    ]


UNAVAILABLE = storage.PauseReason.storage_unavailable


def test_a_locked_database_pauses_a_simulated_session_which_resumes_by_itself(any_database):
    settings = any_database.model_copy(update={"lock_timeout_s": 0.2})
    with TestClient(create_app(settings)) as client:
        auth = sign_in(client)
        session_id = simulated_session(client, auth)
        before = reaches_after(client, auth, session_id, 3)["iteration"]
        with session_row_locked(settings.database_url, session_id):
            time.sleep(2.0)  # ten lock timeouts
        after = reaches_after(client, auth, session_id, before + 3)
        assert after["state"] == "running" and after["pause_reason"] is None
        assert service_changes(client, session_id) == [
            ("pause", UNAVAILABLE),
            ("resume", UNAVAILABLE),
        ]
        as_without_trouble(client, auth, session_id)


def test_a_full_disk_pauses_a_simulated_session_which_resumes_by_itself(settings, small_disk):
    settings = settings.model_copy(
        update={"database_url": f"sqlite:///{small_disk / 'synergyfit.db'}"}
    )
    with TestClient(create_app(settings)) as client:
        auth = sign_in(client)
        session_id = simulated_session(client, auth)
        reaches_after(client, auth, session_id, 3)
        filler = fill(small_disk)
        time.sleep(1.5)
        stalled = client.get(f"/api/sessions/{session_id}", headers=auth).json()
        filler.unlink()
        after = reaches_after(client, auth, session_id, stalled["iteration"] + 3)
        assert after["state"] == "running"
        assert service_changes(client, session_id) == [
            ("pause", UNAVAILABLE),
            ("resume", UNAVAILABLE),
        ]
        as_without_trouble(client, auth, session_id)


def test_after_its_retries_a_session_paused_for_storage_waits_for_the_clinician(
    settings, monkeypatch
):
    monkeypatch.setattr(simulations, "STORAGE_RETRIES", 2)  # 0.25 s, then 0.5 s
    settings = settings.model_copy(update={"lock_timeout_s": 0.2})
    with TestClient(create_app(settings)) as client:
        auth = sign_in(client)
        session_id = simulated_session(client, auth)
        reaches_after(client, auth, session_id, 3)
        with session_row_locked(settings.database_url, session_id):
            time.sleep(2.5)
        paused = session_in(client, auth, session_id, "paused", timeout_s=10)
        assert paused["pause_reason"] == UNAVAILABLE
        time.sleep(1.0)  # no driver takes it on by itself
        still = client.get(f"/api/sessions/{session_id}", headers=auth).json()
        assert (still["state"], still["iteration"]) == ("paused", paused["iteration"])
        assert service_changes(client, session_id) == [("pause", UNAVAILABLE)]
        assert client.post(f"/api/sessions/{session_id}/resume", headers=auth).is_success
        after = reaches_after(client, auth, session_id, paused["iteration"] + 3)
        assert after["state"] == "running"
        as_without_trouble(client, auth, session_id)
