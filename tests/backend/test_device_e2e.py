"""End to end: `synergyfit serve` and `synergyfit device` as real processes, one whole
connected session; and the device's own exactly-once bookkeeping."""

import asyncio
import subprocess

import pytest
from sqlalchemy import select

import storage
from backend.clients.device import ReferenceDevice, task_url
from backend.schemas import SCORE_MAX
from personalizer import SUBJECTS, THETA_MAX, THETA_MIN, GreyBoxPatient
from storage import PersonalizedSynergy
from tests.helpers import ADMIN_PASSWORD, device_command, device_env, reach_lines

ITERATIONS = 150


def test_the_reference_device_plays_a_whole_session(live_server):
    clinic = live_server.clinic()
    session_id, token = clinic.connected_session(
        "E2E-001", ITERATIONS, start_theta=1.0, stop_when_confident=False
    )

    done = subprocess.run(
        device_command(live_server, session_id, "--subject", "B", "--seed", "7"),
        env=device_env(token),
        capture_output=True,
        text=True,
        timeout=180,
    )

    assert done.returncode == 0, done.stdout[-2000:] + done.stderr
    assert f"session finished: {ITERATIONS} reaches acknowledged" in done.stdout
    printed = reach_lines(done.stdout)
    rows = clinic.iterations(session_id)
    assert [r["index"] for r in rows] == list(range(1, ITERATIONS + 1))
    assert [p[0] for p in printed] == list(range(1, ITERATIONS + 1))
    for row, (_, theta, score) in zip(rows, printed, strict=True):
        assert not row["discarded"]
        assert THETA_MIN <= row["theta"] <= THETA_MAX
        assert row["theta"] == pytest.approx(theta, abs=5e-5)
        assert 0 <= row["score"] <= SCORE_MAX
        assert row["score"] == pytest.approx(score, abs=5e-3)
        assert row["mode"] is not None and row["theta_hat"] is not None

    session = clinic.session(session_id)
    assert session["state"] == "finished"
    assert session["iteration"] == ITERATIONS + 1
    assert session["result"]["theta"] == pytest.approx(rows[-1]["theta_hat"])
    assert session["end_reason"] == "planned" and session["personalized_theta"] is None
    signed = {"password": ADMIN_PASSWORD, "override_reason": "a short test session"}
    accepted = clinic.call("POST", f"/api/sessions/{session_id}/accept", json=signed)
    assert accepted["personalized_theta"] == session["result"]["theta"]
    patient = clinic.call("GET", f"/api/patients/{session['patient_id']}")
    assert patient["personalized_theta"] == accepted["personalized_theta"]
    assert patient["personalized_session_id"] == session_id
    # And in the database file itself: one personalized synergy, for this session.
    engine = storage.make_engine(live_server.database_url)
    with storage.make_sessionmaker(engine)() as db:
        synergies = db.scalars(select(PersonalizedSynergy)).all()
    engine.dispose()
    assert [(s.session_id, s.theta) for s in synergies] == [
        (session_id, accepted["personalized_theta"])
    ]


def test_a_resend_is_the_same_message_and_the_patient_reaches_once():
    """An unacknowledged reach is sent again byte for byte; a reach for a new θ is redone from
    the patient's state before it: either way the scores are an uninterrupted patient's."""
    device = ReferenceDevice(GreyBoxPatient(SUBJECTS["A"], seed=3))
    first = asyncio.run(device.reach(1, 1.0))
    assert asyncio.run(device.reach(1, 1.0)) is first  # answer lost, the server still expects 1
    device.acknowledge(2, now=first.sent_at)
    assert device.acknowledged == [first] and device.pending is None
    asyncio.run(device.reach(2, 1.05))
    redone = asyncio.run(device.reach(2, 1.1))  # wanted again at another θ: redo it from before
    assert device.resends == 1

    uninterrupted = GreyBoxPatient(SUBJECTS["A"], seed=3)
    expected = [min(max(uninterrupted.reach(t), 0.0), SCORE_MAX) for t in (1.0, 1.1)]
    assert [first.body["score"], redone.body["score"]] == expected
    assert redone.message == f'{{"iteration": 2, "score": {expected[1]}}}'
    assert device.patient.state == uninterrupted.state  # as if it had reached at 1.0, 1.1 only


def test_the_task_url_is_the_sessions_websocket_without_its_token():
    assert task_url("http://127.0.0.1:8000/", 12) == "ws://127.0.0.1:8000/api/sessions/12/task"
    assert task_url("https://clinic.example/fit", 3) == (
        "wss://clinic.example/fit/api/sessions/3/task"
    )
