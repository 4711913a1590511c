"""Results on a real `synergyfit serve` process: a result the clinician decides on, the warm
start, one live session per patient, hold and release, notes, and the runaway guard."""

import itertools
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from sqlalchemy import select

import storage
from backend.live.lifecycle import FAILED_IN_A_ROW
from backend.local.localserver import ADMIN_PASSWORD, Clinic, LocalServer
from personalizer import THETA_MAX, THETA_MIN
from personalizer.task import MAX_STEP
from storage import ENDED_STATES
from tests.helpers import poll_until

SIGNED = {"password": ADMIN_PASSWORD, "override_reason": "signed in the tests"}
"""A signed acceptance, overriding a verdict that did not converge."""


@pytest.fixture(scope="module")
def clinic(server) -> Iterator[Clinic]:
    clinic = server.clinic()
    yield clinic
    clinic.close()


_codes = iter(range(1, 10_000))


def new_patient(clinic: Clinic, **fields: Any) -> dict:
    return clinic.call("POST", "/api/patients", json={"code": f"R-{next(_codes):03d}", **fields})


def new_session(clinic: Clinic, patient: dict, **body: Any) -> dict:
    return clinic.call("POST", f"/api/patients/{patient['id']}/sessions", json=body)


def run_simulated(clinic: Clinic, patient: dict, task: str = "simulated", **body: Any) -> dict:
    """A simulated session at full speed, started and waited for until it ends."""
    session = new_session(clinic, patient, task=task, speed=1000, **body)
    clinic.call("POST", f"/api/sessions/{session['id']}/start")
    return ended(clinic, session["id"])


def ended(clinic: Clinic, session_id: int) -> dict:
    def read() -> dict | None:
        session = clinic.session(session_id)
        return session if session["state"] in ENDED_STATES else None

    return poll_until(read, timeout_s=60, what=f"session {session_id} ended")


def audit_actions(server: LocalServer, session_id: int) -> list[tuple[str, int | None]]:
    engine = storage.make_engine(server.database_url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            rows = db.execute(
                select(storage.AuditEntry.action, storage.AuditEntry.clinician_id)
                .where(storage.AuditEntry.session_id == session_id)
                .order_by(storage.AuditEntry.id)
            ).all()
    finally:
        engine.dispose()
    return [tuple(r) for r in rows]


class Device:
    """A connected task's device over REST."""

    def __init__(self, clinic: Clinic, session_id: int) -> None:
        token = clinic.call("POST", f"/api/sessions/{session_id}/device-token")["token"]
        self.http = httpx.Client(
            base_url=str(clinic.http.base_url),
            headers={"Authorization": f"Bearer {token}"},
            timeout=30,
        )
        self.url = f"/api/sessions/{session_id}/reaches"
        self.next = self.http.get(f"{self.url}/next").json()

    def reach(self, **result: Any) -> dict:
        answer = self.http.post(self.url, json={"iteration": self.next["iteration"], **result})
        assert answer.status_code == 200, answer.text
        self.next = answer.json()
        return self.next


def test_a_result_is_the_patients_only_when_accepted_and_a_rejected_one_never(server, clinic):
    patient = new_patient(clinic)
    first = run_simulated(clinic, patient, subject="A", seed=3, stop_when_confident=False)
    result = first["result"]
    assert (first["state"], first["end_reason"], first["accepted"]) == ("finished", "planned", None)
    assert result["verdict"] in ("converged", "not-converged", "not-found") and result["reason"]
    assert result["sd"] > 0 and result["lower"] < result["theta"] < result["upper"]
    assert result["scored_reaches"] == 150 and result["repeated_reaches"] == 0
    low, high = result["applied_range"]
    assert clinic.call("GET", f"/api/patients/{patient['id']}")["personalized_theta"] is None

    beyond = {"theta": high + 0.05, **SIGNED}
    outside = clinic.http.post(f"/api/sessions/{first['id']}/accept", json=beyond)
    assert outside.status_code == 422 and "outside the synergies" in outside.text
    assert clinic.session(first["id"])["accepted"] is None
    chosen = round((low + high) / 2, 3)
    accepted = clinic.call(
        "POST", f"/api/sessions/{first['id']}/accept", json={"theta": chosen, **SIGNED}
    )
    assert (accepted["accepted"], accepted["personalized_theta"]) == (True, chosen)
    again = clinic.http.post(
        f"/api/sessions/{first['id']}/reject", json={"reason": "x", "password": ADMIN_PASSWORD}
    )
    assert again.status_code == 409 and "already accepted" in again.text
    record = clinic.call("GET", f"/api/patients/{patient['id']}")
    assert (record["personalized_theta"], record["personalized_session_id"]) == (
        chosen,
        first["id"],
    )

    # A later session starts there; its unconverged result replaces nothing, rejected or not.
    second = run_simulated(clinic, patient, subject="A", seed=4, iterations=12)
    assert second["start_theta"] == chosen and second["prior_session_id"] == first["id"]
    assert second["result"]["verdict"] != "converged" and second["accepted"] is None
    assert clinic.call("GET", f"/api/patients/{patient['id']}")["personalized_theta"] == chosen
    rejected = clinic.call(
        "POST",
        f"/api/sessions/{second['id']}/reject",
        json={"reason": "too short", "password": ADMIN_PASSWORD},
    )
    assert rejected["accepted"] is False and rejected["personalized_theta"] is None
    assert clinic.call("GET", f"/api/patients/{patient['id']}")["personalized_theta"] == chosen
    admin = clinic.call("GET", "/api/auth/me")["id"]
    assert ("accept", admin) in audit_actions(server, first["id"])
    assert ("reject", admin) in audit_actions(server, second["id"])


def test_an_unfinished_or_undecidable_result_cannot_be_accepted(clinic):
    patient = new_patient(clinic)
    session = new_session(clinic, patient, task="connected")
    rejection = {"reason": "x", "password": ADMIN_PASSWORD}
    for state_action, body in (("accept", SIGNED), ("reject", rejection)):
        refused = clinic.http.post(f"/api/sessions/{session['id']}/{state_action}", json=body)
        assert refused.status_code == 409 and refused.json()["state"] == "created"
    clinic.call("POST", f"/api/sessions/{session['id']}/start")
    stopped = clinic.call("POST", f"/api/sessions/{session['id']}/stop")
    assert stopped["end_reason"] == "stopped" and stopped["result"]["scored_reaches"] == 0
    refused = clinic.http.post(f"/api/sessions/{session['id']}/accept", json=SIGNED)
    assert refused.status_code == 409 and refused.json()["state"] == "stopped"


def test_an_optimum_beyond_the_safe_range_is_not_found_and_never_recommended(clinic):
    # θ* = −λ1 / (2 λ0) = 2.8, beyond the safe maximum 2.4.
    beyond = {"lam": [-150.0, 840.0, -1000.0], "phi": [[0, 1], [0.05, 0.3]], "gamma": [0.8, 0.2]}
    session = run_simulated(
        clinic, new_patient(clinic), subject={**beyond, "sigma": 5.0}, seed=1, iterations=80
    )
    result = session["result"]
    assert result["verdict"] == "not-found" and "safe limit" in result["reason"]
    assert result["sd"] is None or result["sd"] > 0  # never a false certainty at a bound
    assert session["converged"] is False
    assert result["theta"] <= result["applied_range"][1] + 0.05


def test_one_running_session_per_patient(clinic):
    patient = new_patient(clinic)
    first, second = (new_session(clinic, patient, task="connected") for _ in range(2))
    clinic.call("POST", f"/api/sessions/{first['id']}/start")
    for action in ("start", "pause"):
        if action == "pause":
            clinic.call("POST", f"/api/sessions/{first['id']}/pause")
        refused = clinic.http.post(f"/api/sessions/{second['id']}/start")
        assert refused.status_code == 409, refused.text
        assert refused.json()["other_session_id"] == first["id"]
        assert clinic.session(second["id"])["state"] == "created"
        # and no new session is created meanwhile: refused at once, naming the live one
        sessions = f"/api/patients/{patient['id']}/sessions"
        created = clinic.http.post(sessions, json={"task": "connected"})
        assert created.status_code == 409, created.text
        assert created.json()["code"] == "another-session-live"
        assert created.json()["other_session_id"] == first["id"]
        assert "before creating another" in created.json()["detail"]
        assert len(clinic.call("GET", sessions)) == 2
    clinic.call("POST", f"/api/sessions/{first['id']}/stop")
    assert clinic.call("POST", f"/api/sessions/{second['id']}/start")["state"] == "running"


def test_hold_reaches_the_chosen_theta_at_the_step_limit_and_release_returns(clinic):
    patient = new_patient(clinic)
    session = new_session(clinic, patient, task="connected", iterations=60)
    refused = clinic.http.post(f"/api/sessions/{session['id']}/hold", json={"theta": 1.6})
    assert refused.status_code == 409  # not running yet
    clinic.call("POST", f"/api/sessions/{session['id']}/start")
    device = Device(clinic, session["id"])
    for _ in range(5):
        device.reach(score=120.0)
    too_far = clinic.http.post(f"/api/sessions/{session['id']}/hold", json={"theta": 2.6})
    assert too_far.status_code == 422
    held = clinic.call("POST", f"/api/sessions/{session['id']}/hold", json={"theta": 1.6})
    assert held["held_theta"] == 1.6
    thetas = [device.next["theta"]]
    for _ in range(12):
        thetas.append(device.reach(score=130.0)["theta"])
    steps = [b - a for a, b in itertools.pairwise(thetas)]
    assert all(abs(s) <= MAX_STEP + 1e-9 for s in steps)
    assert thetas[-1] == 1.6 and thetas[-2] == 1.6  # reached, then kept exactly
    released = clinic.call("POST", f"/api/sessions/{session['id']}/release")
    assert released["held_theta"] is None
    after = [device.next["theta"]]
    for _ in range(6):
        after.append(device.reach(score=110.0)["theta"])
    assert all(abs(b - a) <= MAX_STEP + 1e-9 for a, b in itertools.pairwise(after))
    rows = clinic.iterations(session["id"])
    held_rows = [r for r in rows if r["held"]]
    assert len(held_rows) == 12 and not rows[0]["held"] and not rows[-1]["held"]
    # The personalizer learnt from the held reaches: its estimate moved while θ was held.
    assert len({r["theta_hat"] for r in held_rows}) > 1
    assert all(THETA_MIN <= r["theta"] <= THETA_MAX for r in rows)


def test_notes_are_signed_timestamped_and_listed_in_order(clinic):
    session = new_session(clinic, new_patient(clinic), task="connected")
    url = f"/api/sessions/{session['id']}/notes"
    first = clinic.call("POST", url, json={"text": "socket rubs at the elbow"})
    clinic.call("POST", f"/api/sessions/{session['id']}/start")
    device = Device(clinic, session["id"])
    for _ in range(3):
        device.reach(score=110.0)
    clinic.call("POST", url, json={"text": "refitted the socket"})
    assert first["author"] == "Administrator" and first["at"]
    notes = clinic.call("GET", url)
    assert [n["text"] for n in notes] == ["socket rubs at the elbow", "refitted the socket"]
    assert [n["reach"] for n in notes] == [None, 3]  # before any reach, then at reach 3
    clinic.call("POST", f"/api/sessions/{session['id']}/stop")
    assert clinic.http.post(url, json={"text": ""}).status_code == 422
    assert clinic.http.post("/api/sessions/99999/notes", json={"text": "x"}).status_code == 404
    assert len(clinic.call("GET", url)) == 2


def test_arm_lengths_outside_human_ranges_are_refused_with_the_range(clinic):
    refused = clinic.http.post("/api/patients", json={"code": "ARM-1", "forearm_cm": 10.5})
    assert refused.status_code == 422 and "29" in refused.text and "38" in refused.text
    refused = clinic.http.post("/api/patients", json={"code": "ARM-2", "upper_arm_cm": 60})
    assert refused.status_code == 422 and "24" in refused.text and "38" in refused.text


def test_failed_reaches_pause_the_session_then_stop_it_and_say_why(clinic):
    patient = new_patient(clinic)
    session = new_session(clinic, patient, task="connected", iterations=12)
    clinic.call("POST", f"/api/sessions/{session['id']}/start")
    device = Device(clinic, session["id"])
    device.reach(end_error_cm=1.0, reach_time_s=3.4)  # too slow
    device.reach(end_error_cm=6.0, reach_time_s=3.2)  # both
    for _ in range(FAILED_IN_A_ROW - 2):
        device.reach(end_error_cm=7.5, reach_time_s=1.2, discarded=True)  # missed
    assert device.next["state"] == "paused"
    paused = clinic.session(session["id"])
    assert paused["pause_reason"] == "failed-reaches"
    reasons = [r["discard_reason"] for r in clinic.iterations(session["id"])]
    assert reasons[:3] == [
        "too slow by 0.40 s (3.40 s, the limit is 3 s)",
        "missed the 5 cm zone by 1.00 cm (ended 6.00 cm from the target) and too slow by "
        "0.20 s (3.20 s, the limit is 3 s)",
        "missed the 5 cm zone by 2.50 cm (ended 7.50 cm from the target)",
    ]
    clinic.call("POST", f"/api/sessions/{session['id']}/resume")
    device.reach(score=100.0)  # one scored reach resets the run, not the total
    device.reach(end_error_cm=7.5, reach_time_s=1.2, discarded=True)
    device.reach(end_error_cm=7.5, reach_time_s=1.2, discarded=True)
    ended = clinic.session(session["id"])
    assert (ended["state"], ended["end_reason"]) == ("stopped", "too-many-failed-reaches")
    assert ended["result"]["repeated_reaches"] == 12 and ended["result"]["scored_reaches"] == 1


def test_a_kinematic_session_completes_for_the_extreme_accepted_arms(clinic):
    for upper, forearm in ((24, 29), (24, 38), (38, 29), (38, 38)):
        patient = new_patient(clinic, upper_arm_cm=upper, forearm_cm=forearm)
        done = run_simulated(clinic, patient, "kinematic", iterations=30, seed=2)
        assert done["state"] == "finished", (upper, forearm, done)
        assert done["result"]["repeated_reaches"] < 15


def test_a_confident_session_stops_early_with_its_reason(clinic):
    session = run_simulated(clinic, new_patient(clinic), subject="A", seed=5, iterations=150)
    assert (session["state"], session["end_reason"]) == ("finished", "confident")
    assert session["result"]["verdict"] == "converged"
    assert session["result"]["scored_reaches"] < 150
