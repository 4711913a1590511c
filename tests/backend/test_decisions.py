"""Decisions a clinic can defend: signed with the clinician's password, an override with its
reason for a result that did not converge, a reason for a rejection, and a revocation that
gives the patient back the θ accepted before."""

import pytest

from storage import ENDED_STATES
from tests.helpers import (
    ADMIN_PASSWORD,
    create_session,
    finished_connected,
    session_action,
    session_in,
)

CONVERGES = {
    "task": "simulated",
    "subject": "A",
    "seed": 1,
    "speed": 1000,
    "iterations": 300,
    "stop_when_confident": True,
}
"""A simulated session whose verdict converges (it stops once confident)."""


def finished_converged(client, auth, patient) -> dict:
    session_id = create_session(client, auth, patient, CONVERGES)
    client.post(f"/api/sessions/{session_id}/start", headers=auth)
    session = session_in(client, auth, session_id, *ENDED_STATES)
    assert session["result"]["verdict"] == "converged", session["result"]
    return session


def patient_of(client, auth, session: dict) -> dict:
    return client.get(f"/api/patients/{session['patient_id']}", headers=auth).json()


def audit_actions(client, auth, session: dict) -> list[str]:
    log = client.get("/api/audit", params={"session_id": session["id"]}, headers=auth).json()
    return [entry["action"] for entry in log]


def test_accepting_an_unconverged_result_needs_an_override_with_its_reason(client, auth, patient):
    session = finished_connected(client, auth, patient)
    refused = session_action(client, auth, session, "accept", password=ADMIN_PASSWORD)
    assert refused.status_code == 409 and refused.json()["code"] == "needs-override"
    assert "override_reason" in refused.json()["detail"]
    blank = session_action(
        client, auth, session, "accept", password=ADMIN_PASSWORD, override_reason="  "
    )
    assert blank.status_code == 422
    assert patient_of(client, auth, session)["personalized_theta"] is None

    reason = "Patient reports the last θ felt right; the curve is flat there."
    accepted = session_action(
        client, auth, session, "accept", password=ADMIN_PASSWORD, override_reason=reason
    ).json()
    theta = session["result"]["theta"]
    assert (accepted["accepted"], accepted["personalized_theta"]) == (True, theta)
    [signature] = accepted["signatures"]
    assert signature["action"] == "accept" and signature["override"] is True
    assert signature["reason"] == reason and signature["signed_by"] == "Administrator"
    assert signature["meaning"] == f"accepted θ = {theta:.3f} as the patient's personalized θ"
    assert signature["theta"] == theta and signature["at"]
    record = patient_of(client, auth, session)
    assert record["personalized_theta"] == theta
    assert record["personalized_session_id"] == session["id"]
    assert record["personalized_verdict"] == session["result"]["verdict"]


def test_a_wrong_password_refuses_every_decision_and_changes_nothing(client, auth, patient):
    session = finished_connected(client, auth, patient)
    before = audit_actions(client, auth, session)
    for action, body in (
        ("accept", {"override_reason": "flat curve"}),
        ("reject", {"reason": "too few reaches"}),
        ("revoke", {"reason": "wrong patient"}),
    ):
        refused = session_action(client, auth, session, action, password="not the password", **body)
        assert refused.status_code == 401, refused.text
        assert refused.json()["code"] == "wrong-password"
    again = client.get(f"/api/sessions/{session['id']}", headers=auth).json()
    assert (again["accepted"], again["signatures"]) == (None, [])
    assert audit_actions(client, auth, session) == before
    assert patient_of(client, auth, session)["personalized_theta"] is None
    # the token is still good: a wrong signature is not a sign-out
    assert client.get("/api/auth/me", headers=auth).status_code == 200


def test_signature_guesses_count_against_the_sign_in_limit(client, auth, patient):
    session = finished_connected(client, auth, patient)
    codes = [
        session_action(
            client, auth, session, "reject", password=f"guess {k}", reason="x"
        ).status_code
        for k in range(6)
    ]
    assert codes == [401] * 5 + [429]
    limited = session_action(client, auth, session, "reject", password=ADMIN_PASSWORD, reason="x")
    assert limited.status_code == 429 and limited.json()["code"] == "too-many-sign-ins"
    assert client.get(f"/api/sessions/{session['id']}", headers=auth).json()["accepted"] is None


@pytest.mark.parametrize("body", [{}, {"reason": ""}, {"reason": " \n "}])
def test_a_rejection_needs_a_reason(client, auth, patient, body):
    session = finished_connected(client, auth, patient)
    refused = session_action(client, auth, session, "reject", password=ADMIN_PASSWORD, **body)
    assert refused.status_code == 422 and refused.json()["code"] == "invalid-input"
    assert client.get(f"/api/sessions/{session['id']}", headers=auth).json()["accepted"] is None


def test_a_rejection_is_signed_with_its_reason(client, auth, patient):
    session = finished_connected(client, auth, patient)
    rejected = session_action(
        client, auth, session, "reject", password=ADMIN_PASSWORD, reason="Socket slipped"
    ).json()
    assert rejected["accepted"] is False
    [signature] = rejected["signatures"]
    assert (signature["action"], signature["reason"]) == ("reject", "Socket slipped")
    assert signature["meaning"] == "rejected: the result is not the patient's θ"


def test_revoke_returns_the_patient_to_the_theta_accepted_before(client, auth, patient):
    first = finished_converged(client, auth, patient)
    accepted = session_action(client, auth, first, "accept", password=ADMIN_PASSWORD).json()
    assert accepted["signatures"][0]["override"] is False
    second = finished_connected(client, auth, patient)
    session_action(client, auth, second, "accept", password=ADMIN_PASSWORD, override_reason="flat")
    assert patient_of(client, auth, second)["personalized_session_id"] == second["id"]

    refused = session_action(client, auth, second, "revoke", password=ADMIN_PASSWORD)
    assert refused.status_code == 422  # a revocation needs its reason
    revoked = session_action(
        client, auth, second, "revoke", password=ADMIN_PASSWORD, reason="Wrong arm"
    )
    assert revoked.status_code == 200, revoked.text
    revoked = revoked.json()
    assert (
        revoked["accepted"] is True and revoked["revoked_at"] is not None
    )  # accepted, then revoked
    assert revoked["personalized_theta"] is None
    assert [s["action"] for s in revoked["signatures"]] == ["accept", "revoke"]
    assert revoked["signatures"][1]["reason"] == "Wrong arm"
    record = patient_of(client, auth, second)
    assert record["personalized_theta"] == accepted["personalized_theta"]
    assert record["personalized_session_id"] == first["id"]
    assert "revoke" in audit_actions(client, auth, second)

    again = session_action(client, auth, second, "revoke", password=ADMIN_PASSWORD, reason="twice")
    assert again.status_code == 409 and again.json()["code"] == "not-accepted"
    session_action(client, auth, first, "revoke", password=ADMIN_PASSWORD, reason="Device changed")
    assert patient_of(client, auth, first)["personalized_theta"] is None  # none before it


def test_a_rejected_or_undecided_result_cannot_be_revoked(client, auth, patient):
    session = finished_connected(client, auth, patient)
    refused = session_action(client, auth, session, "revoke", password=ADMIN_PASSWORD, reason="x")
    assert refused.status_code == 409 and refused.json()["code"] == "not-accepted"
    session_action(client, auth, session, "reject", password=ADMIN_PASSWORD, reason="x")
    refused = session_action(client, auth, session, "revoke", password=ADMIN_PASSWORD, reason="x")
    assert refused.status_code == 409 and refused.json()["code"] == "not-accepted"
