"""The θ that reaches the prosthesis: an accepted θ sent to the patient's prosthesis (by its
serial), acknowledged by the device (a real `synergyfit device --serial`), and kept as the
prosthesis's history; and the record of a real patient it needs."""

import subprocess
import time

import storage
from backend.local.localserver import ADMIN_PASSWORD
from tests.helpers import device_command, device_env, finished_connected, session_action

SERIAL = "SE-2231-0457"
OVERRIDE = {"password": ADMIN_PASSWORD, "override_reason": "a short session"}


def test_a_patient_record_keeps_the_amputation_the_residual_limb_and_the_prosthesis(client, auth):
    body = {
        "code": "P-REC",
        "side": "left",
        "amputation_level": "transhumeral",
        "residual_limb_cm": 15.0,  # a typical short residual limb: no kinematic segment's limit
        "prosthesis_model": "Elbow E2",
        "prosthesis_serial": SERIAL,
    }
    patient = client.post("/api/patients", json=body, headers=auth)
    assert patient.status_code == 201, patient.text
    assert {k: patient.json()[k] for k in body} == body
    refused = client.post(
        "/api/patients", json={"code": "P-BAD", "amputation_level": "knee"}, headers=auth
    )
    assert refused.status_code == 422
    limits = client.get("/openapi.json").json()["components"]["schemas"]["PatientIn"]
    upper = limits["properties"]["upper_arm_cm"]["anyOf"][0]
    assert (upper["minimum"], upper["maximum"]) == (24.0, 38.0)
    assert "model" in upper["description"]


def test_configure_is_sent_to_the_serial_acknowledged_once_and_kept(client, auth, db):
    patient = client.post(
        "/api/patients", json={"code": "P-CONF", "prosthesis_serial": SERIAL}, headers=auth
    ).json()
    session = finished_connected(client, auth, patient)
    refused = session_action(client, auth, session, "configure")
    assert refused.status_code == 409 and refused.json()["code"] == "not-accepted"
    accepted = session_action(client, auth, session, "accept", **OVERRIDE).json()
    token = client.post(f"/api/sessions/{session['id']}/device-token", headers=auth).json()
    device = {"Authorization": f"Bearer {token['token']}"}
    configure = f"/api/sessions/{session['id']}/configure"
    assert client.get(configure, headers=device).status_code == 204  # nothing sent yet
    assert client.get(configure, headers=auth).status_code == 401  # a device's endpoint

    sent = client.post(configure, headers=auth)
    assert sent.status_code == 201, sent.text
    assert sent.json()["acknowledged_at"] is None and sent.json()["serial"] == SERIAL
    message = client.get(configure, headers=device).json()
    decision = accepted["signatures"][0]["id"]
    assert message == {
        "type": "configure",
        "configuration": sent.json()["id"],
        "theta": accepted["personalized_theta"],
        "session": session["id"],
        "decision": decision,
        "serial": SERIAL,
    }
    configured = f"/api/sessions/{session['id']}/configured"
    wrong = {"configuration": message["configuration"], "serial": "OTHER-1"}
    refused = client.post(configured, json=wrong, headers=device)
    assert refused.status_code == 409 and refused.json()["code"] == "wrong-prosthesis"
    history = f"/api/patients/{patient['id']}/prosthesis"
    assert client.get(history, headers=auth).json() == []
    body = {"configuration": message["configuration"], "serial": SERIAL}
    acknowledged = client.post(configured, json=body, headers=device).json()
    again = client.post(configured, json=body, headers=device).json()
    assert acknowledged["acknowledged_at"] is not None and again == acknowledged  # once
    [held] = client.get(history, headers=auth).json()
    assert (held["serial"], held["theta"], held["session_id"], held["decision_id"]) == (
        SERIAL,
        accepted["personalized_theta"],
        session["id"],
        decision,
    )
    assert client.get(configure, headers=device).status_code == 204
    [row] = storage.prosthesis_history(db, patient["id"])  # in the database itself
    assert (row.serial, row.signature_id) == (SERIAL, decision)


def test_configure_needs_a_serial_on_the_record(client, auth):
    patient = client.post("/api/patients", json={"code": "P-NOSN"}, headers=auth).json()
    session = finished_connected(client, auth, patient)
    session_action(client, auth, session, "accept", **OVERRIDE)
    refused = session_action(client, auth, session, "configure")
    assert refused.status_code == 409 and refused.json()["code"] == "no-prosthesis"


def test_the_reference_device_holds_the_accepted_theta_and_acknowledges_it(live_server):
    clinic = live_server.clinic()
    session_id, token = clinic.connected_session("E2E-CONF", 20, stop_when_confident=False)
    patient_id = clinic.session(session_id)["patient_id"]
    clinic.call("PATCH", f"/api/patients/{patient_id}", json={"prosthesis_serial": SERIAL})
    device = subprocess.Popen(
        device_command(
            live_server, session_id, "--subject", "B", "--seed", "3", "--serial", SERIAL
        ),
        env=device_env(token),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while clinic.session(session_id)["state"] != "finished":
            assert time.monotonic() < deadline and device.poll() is None
            time.sleep(0.2)
        low, high = clinic.session(session_id)["result"]["applied_range"]
        chosen = {**OVERRIDE, "theta": round((low + high) / 2, 3)}  # a θ the patient tried
        accepted = clinic.call("POST", f"/api/sessions/{session_id}/accept", json=chosen)
        clinic.call("POST", f"/api/sessions/{session_id}/configure")
        stdout, stderr = device.communicate(timeout=60)
    finally:
        device.kill()
    assert device.returncode == 0, stdout[-2000:] + stderr
    theta = accepted["personalized_theta"]
    assert f"prosthesis {SERIAL}: holds θ = {theta:.4f} (session {session_id}," in stdout
    [held] = clinic.call("GET", f"/api/patients/{patient_id}/prosthesis")
    assert (held["serial"], held["theta"]) == (SERIAL, theta)
    assert held["acknowledged_at"] is not None


def test_a_superseded_acceptance_says_so_and_is_not_sent_to_the_prosthesis(client, auth):
    patient = client.post(
        "/api/patients", json={"code": "P-SUPER", "prosthesis_serial": SERIAL}, headers=auth
    ).json()
    first = finished_connected(client, auth, patient)
    assert session_action(client, auth, first, "accept", **OVERRIDE).status_code == 200
    second = finished_connected(client, auth, patient)
    assert session_action(client, auth, second, "accept", **OVERRIDE).status_code == 200

    old = client.get(f"/api/sessions/{first['id']}", headers=auth).json()
    assert old["personalized_theta"] is not None and old["superseded_by"] == second["id"]
    assert client.get(f"/api/sessions/{second['id']}", headers=auth).json()["superseded_by"] is None
    refused = session_action(client, auth, first, "configure")
    assert refused.status_code == 409 and refused.json()["code"] == "superseded", refused.text
    assert "session" in refused.json()["detail"]
    assert session_action(client, auth, second, "configure").status_code == 201

    revoke = {"password": ADMIN_PASSWORD, "reason": "wrong arm"}
    assert session_action(client, auth, second, "revoke", **revoke).status_code == 200
    again = client.get(f"/api/sessions/{first['id']}", headers=auth).json()
    assert again["superseded_by"] is None  # the patient's θ is the first session's again
    record = client.get(f"/api/patients/{patient['id']}", headers=auth).json()
    assert record["personalized_session_id"] == first["id"]
    assert session_action(client, auth, first, "configure").status_code == 201
