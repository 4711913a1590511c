"""A patient's record, or one session's, as a FHIR R4B `Bundle` of type collection.

Every entry's `fullUrl` is a ``urn:uuid:`` derived from the clinic's patient identifier
system and our row id (UUID 5), so every reference resolves inside the bundle and two
exports of the same record name its resources alike.
"""

import uuid
from datetime import datetime

from fhir.resources.R4B.bundle import Bundle
from fhir.resources.R4B.resource import Resource

from backend.views.fhir import resources
from backend.views.fhir.record import PatientRecord, SessionRecord
from storage import Patient

Reference = resources.Reference


class _Entries:
    def __init__(self, identifier_system: str) -> None:
        self.namespace = uuid.uuid5(uuid.NAMESPACE_URL, identifier_system)
        self.entries: dict[str, Resource] = {}

    def reference(self, kind: str, key: int) -> Reference:
        return {"reference": f"urn:uuid:{uuid.uuid5(self.namespace, f'{kind}/{key}')}"}

    def add(self, kind: str, key: int, resource: Resource) -> Reference:
        reference = self.reference(kind, key)
        resource.id = reference["reference"].removeprefix("urn:uuid:")
        self.entries.setdefault(reference["reference"], resource)
        return reference


def _session(
    entries: _Entries, record: SessionRecord, subject: Reference, device: Reference
) -> None:
    report = record.report
    people = {report.clinician.id: report.clinician} | {n.author.id: n.author for n in record.notes}
    authors = {
        id_: entries.add("clinician", id_, resources.practitioner(c)) for id_, c in people.items()
    }
    procedure = entries.add(
        "session",
        report.session.id,
        resources.procedure(record, subject, authors[report.clinician.id], device, authors),
    )
    scores = [
        entries.add(f"session/{o.code.coding[0].code}", report.session.id, o)
        for o in resources.score_observations(record, subject, procedure)
    ]
    if record.accepted_theta is not None:
        observation = resources.theta_observation(record, subject, procedure, scores)
        entries.add("session/theta", report.session.id, observation)
    entries.add(
        "session/report", report.session.id, resources.report_document(record, subject, procedure)
    )


def _bundle(
    identifier_system: str, patient: Patient, sessions: list[SessionRecord], generated_at: datetime
) -> Bundle:
    entries = _Entries(identifier_system)
    subject = entries.add("patient", patient.id, resources.patient(patient, identifier_system))
    device = entries.add("prosthesis", patient.id, resources.prosthesis(patient, subject))
    for record in sessions:
        _session(entries, record, subject, device)
    return Bundle(
        type="collection",
        timestamp=generated_at,
        entry=[{"fullUrl": url, "resource": r} for url, r in entries.entries.items()],
    )


def patient_bundle(record: PatientRecord, identifier_system: str) -> Bundle:
    """The patient, the prosthesis, and every session with its results and report."""
    return _bundle(
        identifier_system, record.patient, record.sessions, record.provenance.generated_at
    )


def session_bundle(record: SessionRecord, identifier_system: str) -> Bundle:
    """One session, with the patient and prosthesis it refers to."""
    report = record.report
    return _bundle(identifier_system, report.patient, [record], report.provenance.generated_at)
