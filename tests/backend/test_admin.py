"""Administration: clinicians' accounts and the audit log, for admins only."""

from datetime import UTC, datetime, timedelta

from tests.helpers import ADMIN_EMAIL, sign_in

DR = {"email": "dr@clinic.example", "display_name": "Dr Grey", "password": "a long password"}


def test_an_admin_lists_deactivates_and_resets_a_clinician(client, auth):
    dr = client.post("/api/clinicians", json=DR, headers=auth).json()
    listed = client.get("/api/clinicians", headers=auth).json()
    assert [c["email"] for c in listed] == [ADMIN_EMAIL, DR["email"]]
    dr_auth = sign_in(client, DR["email"], DR["password"])

    off = client.patch(f"/api/clinicians/{dr['id']}", json={"active": False}, headers=auth)
    assert off.status_code == 200 and off.json()["active"] is False
    refused = client.get("/api/patients", headers=dr_auth)  # their sign-in ends at once
    assert refused.status_code == 401 and refused.json()["code"] == "account-deactivated"
    wrong = client.post("/api/auth/token", data={"username": DR["email"], "password": "x"})
    assert wrong.json()["code"] == "wrong-credentials"

    client.patch(f"/api/clinicians/{dr['id']}", json={"active": True}, headers=auth)
    reset = client.post(
        f"/api/clinicians/{dr['id']}/password", json={"password": "a new long one"}, headers=auth
    )
    assert reset.status_code == 204
    sign_in(client, DR["email"], "a new long one")
    old = client.post("/api/auth/token", data={"username": DR["email"], "password": "x" * 12})
    assert old.status_code == 401

    actions = [e["action"] for e in client.get("/api/audit", headers=auth).json()]
    assert actions[:3] == ["sign-in", "reset-password", "update-clinician"]  # newest first


def test_an_admin_cannot_lock_themself_out(client, auth):
    me = client.get("/api/auth/me", headers=auth).json()
    for change in ({"active": False}, {"role": "clinician"}):
        r = client.patch(f"/api/clinicians/{me['id']}", json=change, headers=auth)
        assert r.status_code == 409 and r.json()["code"] == "own-account"
    assert client.get("/api/auth/me", headers=auth).json()["active"] is True


def test_a_bad_change_is_refused_and_changes_nothing(client, auth):
    dr = client.post("/api/clinicians", json=DR, headers=auth).json()
    for change in (
        {"active": None},  # found by the fuzzer: a NULL for a NOT NULL column was a 500
        {"display_name": None},
        {"role": None},
        {"display_name": "Dr\x00Grey"},
        {"display_name": "Dr\nGrey"},
        {"active": "false"},
        {"role": "owner"},
    ):
        r = client.patch(f"/api/clinicians/{dr['id']}", json=change, headers=auth)
        assert r.status_code == 422, change
    listed = client.get("/api/clinicians", headers=auth).json()[1]
    assert (listed["display_name"], listed["active"], listed["role"]) == (
        DR["display_name"],
        True,
        "clinician",
    )


def test_only_admins_administer(client, auth):
    dr = client.post("/api/clinicians", json=DR, headers=auth).json()
    dr_auth = sign_in(client, DR["email"], DR["password"])
    for method, path, body in (
        ("get", "/api/clinicians", None),
        ("patch", f"/api/clinicians/{dr['id']}", {"active": False}),
        ("post", f"/api/clinicians/{dr['id']}/password", {"password": "0123456789ab"}),
        ("get", "/api/audit", None),
    ):
        r = client.request(method, path, json=body, headers=dr_auth)
        assert r.status_code == 403 and r.json()["code"] == "admin-only", path
    assert client.get("/api/clinicians", headers=auth).json()[1]["active"] is True


def test_the_audit_log_filters_by_who_what_patient_and_time(client, auth, patient):
    dr = client.post("/api/clinicians", json=DR, headers=auth).json()
    dr_auth = sign_in(client, DR["email"], DR["password"])
    other = client.post("/api/patients", json={"code": "P-002"}, headers=dr_auth).json()
    log = lambda **q: client.get("/api/audit", params=q, headers=auth).json()  # noqa: E731

    assert [e["patient_id"] for e in log(action="create-patient")] == [other["id"], patient["id"]]
    assert [e["action"] for e in log(clinician_id=dr["id"])] == ["create-patient", "sign-in"]
    assert {e["patient_id"] for e in log(patient_id=patient["id"])} == {patient["id"]}
    later = (datetime.now(UTC) + timedelta(minutes=1)).isoformat()
    assert log(since=later) == [] and len(log(until=later)) == len(log())
    assert len(log(limit=2)) == 2
    bad = client.get("/api/audit", params={"since": "yesterday"}, headers=auth)
    assert bad.status_code == 422 and bad.json()["code"] == "invalid-input"
