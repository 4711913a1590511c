"""FHIR R4 export: every bundle is parsed back with fhir.resources (R4B), its
references resolve inside it, and its values are the stored ones."""

import hashlib
from collections import Counter
from collections.abc import Iterator
from datetime import datetime
from importlib.metadata import version
from typing import Any

import numpy as np
import pytest
from fhir.resources.R4B.bundle import Bundle

import storage
from backend import cli
from storage import ENDED_STATES
from tests.helpers import (
    ADMIN_EMAIL,
    ADMIN_PASSWORD,
    SIMULATED,
    create_session,
    pdf_text,
    session_in,
    sign_in,
)

SYSTEM = "https://clinic.example/fhir/patient-code"


@pytest.fixture
def settings(settings):
    return settings.model_copy(update={"fhir_patient_system": SYSTEM})


def play_connected(client, auth, patient, slow: tuple[int, ...]) -> int:
    """A connected session of 12 scored reaches over REST; the `slow` ones took 3.4 s."""
    session_id = create_session(client, auth, patient, {"task": "connected", "iterations": 12})
    client.post(f"/api/sessions/{session_id}/start", headers=auth)
    token = client.post(f"/api/sessions/{session_id}/device-token", headers=auth).json()["token"]
    index, scored = 1, 0
    while scored < 12:
        reach = {
            "iteration": index,
            "end_error_cm": 0.5 + 0.1 * (index % 5),
            "reach_time_s": 3.4 if index in slow else 0.9 + 0.05 * (index % 4),
        }
        answer = client.post(
            f"/api/sessions/{session_id}/reaches",
            json=reach,
            headers={"Authorization": f"Bearer {token}"},
        )
        assert answer.status_code == 200, answer.text
        index, scored = index + 1, scored + (index not in slow)
    return session_id


def call(client, method: str, path: str, headers: dict, **body: Any) -> dict:
    response = client.request(method, path, headers=headers, **body)
    assert response.status_code in (200, 201), response.text
    return response.json()


@pytest.fixture
def sessions(client, auth, patient) -> list[dict[str, Any]]:
    """P-001's sessions, oldest first: a connected one, its result accepted and two
    clinicians' notes on it; a connected one with three discarded reaches, its result rejected;
    a simulated one run to its finish (practice, not the patient); and a connected one created
    but never started."""
    first = play_connected(client, auth, patient, slow=())
    second = {"email": "two@clinic.example", "display_name": "Dr Two", "password": "x" * 12}
    call(client, "POST", "/api/clinicians", auth, json=second)
    notes = [(auth, "Tired after reach 40"), (sign_in(client, second["email"], "x" * 12), "ok")]
    for author, text in notes:
        call(client, "POST", f"/api/sessions/{first}/notes", author, json={"text": text})
    signed = {"password": ADMIN_PASSWORD, "override_reason": "flat curve"}
    call(client, "POST", f"/api/sessions/{first}/accept", auth, json=signed)
    connected = play_connected(client, auth, patient, slow=(3, 7, 8))
    rejection = {"password": ADMIN_PASSWORD, "reason": "slow reaches"}
    call(client, "POST", f"/api/sessions/{connected}/reject", auth, json=rejection)
    simulated = create_session(client, auth, patient, SIMULATED)
    call(client, "POST", f"/api/sessions/{simulated}/start", auth)
    session_in(client, auth, simulated, *ENDED_STATES)
    create_session(client, auth, patient, {"task": "connected", "iterations": 12})
    found = call(client, "GET", f"/api/patients/{patient['id']}/sessions", auth)
    return sorted(found, key=lambda s: s["id"])


def references(node: Any) -> Iterator[str]:
    """Every `Reference.reference` anywhere in a resource's JSON."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "reference":
                yield value
            else:
                yield from references(value)
    elif isinstance(node, list):
        for value in node:
            yield from references(value)


def parsed(body: bytes) -> tuple[Bundle, dict[str, Any]]:
    """The bundle as fhir.resources reads it, and its resources by fullUrl; asserts that
    every reference resolves inside the bundle."""
    bundle = Bundle.model_validate_json(body)
    assert bundle.type == "collection"
    resources = {e.fullUrl: e.resource for e in bundle.entry}
    assert len(resources) == len(bundle.entry)
    for url, resource in resources.items():
        assert url == f"urn:uuid:{resource.id}"
        unresolved = set(references(resource.model_dump())) - set(resources)
        assert not unresolved, f"{resource.get_resource_type()} points outside: {unresolved}"
    return bundle, resources


def of_type(resources: dict[str, Any], kind: str) -> dict[str, Any]:
    return {url: r for url, r in resources.items() if r.get_resource_type() == kind}


def number(quantity: Any) -> float:
    """A FHIR decimal as the float it was written from (JSON keeps its shortest repr)."""
    return float(quantity.value)


def coded(resource: Any) -> str:
    return resource.code.coding[0].code


def test_the_patient_bundle_round_trips_every_session(
    client, auth, patient, sessions, db, tmp_path
):
    response = client.get(f"/api/patients/{patient['id']}/fhir", headers=auth)
    assert response.status_code == 200
    [entry] = [e for e in storage.audit_log(db) if e.action == "export"]
    assert (entry.detail, entry.patient_id) == ({"format": "fhir", "of": "patient"}, patient["id"])
    assert response.headers["content-type"] == "application/fhir+json"
    bundle, resources = parsed(response.content)
    counts = Counter(r.get_resource_type() for r in resources.values())
    # 2 ended sessions × 4 summaries, 1 accepted θ, the created session's 2 reach counts.
    assert counts == dict(
        Patient=1, Device=1, Practitioner=2, Procedure=3, Observation=11, DocumentReference=3
    )

    [(subject_url, subject)] = of_type(resources, "Patient").items()
    assert [(i.system, i.value) for i in subject.identifier] == [(SYSTEM, "P-001")]
    assert subject.name is None  # none was recorded
    [device] = of_type(resources, "Device").values()
    assert device.patient.reference == subject_url
    assert [(p.type.coding[0].code, number(p.valueQuantity[0])) for p in device.property] == [
        ("forearm-length", 36.0)
    ]
    practitioners = of_type(resources, "Practitioner").items()
    clinicians = {c.telecom[0].value: url for url, c in practitioners}
    assert set(clinicians) == {ADMIN_EMAIL, "two@clinic.example"}
    by_name = {c.name[0].text: url for url, c in practitioners}

    procedures = list(of_type(resources, "Procedure").items())
    practice = [s for s in sessions if s["task"] == "simulated"]
    assert len(practice) == 1  # a simulated session is not the patient's: not in the record
    sessions = [s for s in sessions if s["task"] != "simulated"]
    refused = client.get(f"/api/sessions/{practice[0]['id']}/fhir", headers=auth)
    assert refused.status_code == 409 and refused.json()["code"] == "practice-session"
    observations = of_type(resources, "Observation").items()
    documents = of_type(resources, "DocumentReference").values()
    accepted = call(client, "GET", f"/api/patients/{patient['id']}", auth)
    for session, (procedure_url, procedure) in zip(sessions, procedures, strict=True):
        assert procedure.subject.reference == subject_url
        assert procedure.performer[0].actor.reference == clinicians[ADMIN_EMAIL]
        assert procedure.focalDevice[0].manipulated.reference == f"urn:uuid:{device.id}"
        rows = call(client, "GET", f"/api/sessions/{session['id']}/iterations", auth)
        urls = {coded(o): url for url, o in observations if o.partOf[0].reference == procedure_url}
        mine = {code: resources[url] for code, url in urls.items()}
        [document] = [d for d in documents if d.context.related[0].reference == procedure_url]
        if session["state"] == "created":
            assert procedure.status == "preparation" and procedure.performedPeriod is None
            assert sorted(mine) == ["discarded-reaches", "scored-reaches"]
            assert mine["scored-reaches"].status == "preliminary"
            continue
        assert procedure.status == "completed"
        assert procedure.statusReason.text == session["end_reason"]
        period = procedure.performedPeriod
        assert period.start == datetime.fromisoformat(session["started_at"])
        assert period.end == datetime.fromisoformat(session["ended_at"])

        scores = [r["score"] for r in rows if not r["discarded"]]
        assert number(mine["score-mean-first-10"].valueQuantity) == np.mean(scores[:10])
        assert number(mine["score-mean-last-10"].valueQuantity) == np.mean(scores[-10:])
        assert mine["score-mean-last-10"].valueQuantity.code == "{score}"
        assert mine["scored-reaches"].valueInteger == len(scores)
        assert mine["discarded-reaches"].valueInteger == len(rows) - len(scores)

        attachment = document.content[0].attachment  # base64 in the JSON, decoded by the model
        pdf = attachment.data
        assert pdf.startswith(b"%PDF") and attachment.size == len(pdf)
        assert attachment.hash == hashlib.sha1(pdf).digest()
        assert document.docStatus == "final" and document.type.coding[0].code == "28570-0"
        assert "P-001" in pdf_text(pdf, tmp_path)
        if session["accepted"] is False:  # rejected: its result is not the patient's θ
            assert "synergy-theta" not in mine and procedure.note is None
            continue

        notes = call(client, "GET", f"/api/sessions/{session['id']}/notes", auth)
        assert [(n.text, n.time, n.authorReference.reference) for n in procedure.note] == [
            (n["text"], datetime.fromisoformat(n["at"]), by_name[n["author"]]) for n in notes
        ]
        assert len(notes) == 2
        theta, result = mine["synergy-theta"], session["result"]
        assert theta.status == "final"
        assert number(theta.valueQuantity) == accepted["personalized_theta"] == result["theta"]
        assert (theta.valueQuantity.system, theta.valueQuantity.code) == (
            "http://unitsofmeasure.org",
            "1",
        )
        parts = {c.code.coding[0].code: number(c.valueQuantity) for c in theta.component}
        assert parts == {
            "theta-sd": result["sd"],
            "theta-lower-95": result["lower"],
            "theta-upper-95": result["upper"],
        }
        assert theta.interpretation[0].coding[0].code == result["verdict"]
        assert theta.note[0].text == result["reason"]
        method = theta.method.coding[0]
        assert (method.code, method.version) == (session["personalizer"], version("synergyfit"))
        summaries = {url for code, url in urls.items() if code != "synergy-theta"}
        assert {d.reference for d in theta.derivedFrom} == summaries
    assert bundle.timestamp is not None


def test_a_session_bundle_holds_that_session_and_whom_it_refers_to(client, auth, settings):
    patient = client.post(
        "/api/patients", json={"code": "P-002", "display_name": "Ada Example"}, headers=auth
    ).json()
    session_id = play_connected(client, auth, patient, slow=())
    response = client.get(f"/api/sessions/{session_id}/fhir", headers=auth)
    assert response.status_code == 200
    _, resources = parsed(response.content)
    counts = Counter(r.get_resource_type() for r in resources.values())
    # Its result is undecided: 4 summaries, no personalized θ.
    assert counts == dict(
        Patient=1, Device=1, Practitioner=1, Procedure=1, Observation=4, DocumentReference=1
    )
    [subject] = of_type(resources, "Patient").values()
    assert subject.name[0].text == "Ada Example"
    [device] = of_type(resources, "Device").values()
    assert device.property is None  # no arm lengths or side recorded
    discarded = [
        o for o in of_type(resources, "Observation").values() if coded(o) == "discarded-reaches"
    ]
    assert discarded[0].valueInteger == 0


def test_exports_are_audited_refused_without_sign_in_and_stable(
    client, auth, patient, sessions, settings, db, tmp_path, monkeypatch
):
    urls = [f"/api/patients/{patient['id']}/fhir", f"/api/sessions/{sessions[1]['id']}/fhir"]
    before = len(storage.audit_log(db))
    for url in urls:
        assert client.get(url).status_code == 401
    for url in ("/api/patients/999/fhir", "/api/sessions/999/fhir"):
        response = client.get(url, headers=auth)
        assert response.status_code == 404 and "999" in response.json()["detail"]
    assert len(storage.audit_log(db)) == before

    from_api = parsed(client.get(urls[1], headers=auth).content)[1]
    out = tmp_path / "P-001.fhir.json"
    database = ["--database-url", settings.database_url]
    monkeypatch.setenv("SYNERGYFIT_FHIR_PATIENT_SYSTEM", SYSTEM)  # the clinic's, as the server's
    assert cli.main(["export-fhir", "--patient", "P-001", "--out", str(out), *database]) == 0
    from_shell = parsed(out.read_bytes())[1]
    assert set(from_api) < set(from_shell)  # the same resources under the same ids
    assert len(of_type(from_shell, "Procedure")) == 3
    missing = ["export-fhir", "--patient", "nobody", "--out", str(tmp_path / "x.json")]
    assert cli.main([*missing, *database]) == 1

    db.expire_all()
    entries = [e for e in storage.audit_log(db) if e.action == "export"]
    assert [(e.detail, e.session_id, e.clinician_id is None) for e in entries] == [
        ({"format": "fhir", "of": "session"}, sessions[1]["id"], False),
        ({"format": "fhir", "of": "patient", "via": "command line"}, None, True),
    ]
    assert all(e.patient_id == patient["id"] for e in entries)
