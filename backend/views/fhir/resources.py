"""One FHIR R4B resource per SynergyFit fact, built and validated by `fhir.resources`.

Each builder takes what it shows and the references (``{"reference": "urn:uuid:…"}``) to
the resources it points at; `backend.views.fhir.bundle` assigns the ids and puts them together.
"""

import base64
import hashlib
from importlib.metadata import version
from typing import Any

from fhir.resources.R4B.device import Device
from fhir.resources.R4B.documentreference import DocumentReference
from fhir.resources.R4B.observation import Observation
from fhir.resources.R4B.patient import Patient
from fhir.resources.R4B.practitioner import Practitioner
from fhir.resources.R4B.procedure import Procedure

from backend.views.fhir import codes
from backend.views.fhir.record import Note, SessionRecord
from storage import Clinician, FittingSession, SessionState
from storage import Patient as PatientRow

Reference = dict[str, str]

PROCEDURE_STATUS = {
    SessionState.created: "preparation",
    SessionState.running: "in-progress",
    SessionState.paused: "on-hold",
    SessionState.finished: "completed",
    SessionState.stopped: "stopped",
    SessionState.failed: "stopped",
}
"""Session state → FHIR event-status."""
ENDED = (SessionState.finished, SessionState.stopped, SessionState.failed)


def patient(row: PatientRow, identifier_system: str) -> Patient:
    """Our pseudonymous code is the identifier; a name only if one was recorded."""
    return Patient(
        identifier=[{"use": "usual", "system": identifier_system, "value": row.code}],
        name=[{"text": row.display_name}] if row.display_name else None,
    )


def practitioner(clinician: Clinician) -> Practitioner:
    return Practitioner(
        name=[{"text": clinician.display_name}],
        telecom=[{"system": "email", "value": clinician.email}],
    )


def prosthesis(row: PatientRow, subject: Reference) -> Device:
    properties: list[dict[str, Any]] = []
    if row.forearm_cm is not None:
        properties.append(
            {
                "type": codes.concept("forearm-length"),
                "valueQuantity": [codes.centimetres(row.forearm_cm)],
            }
        )
    if row.side is not None:
        properties.append({"type": codes.concept("side"), "valueCode": [{"text": str(row.side)}]})
    name = codes.CONCEPTS["synergistic-prosthetic-elbow"]
    return Device(
        status="active",
        type=codes.concept("synergistic-prosthetic-elbow"),
        deviceName=[{"name": name, "type": "user-friendly-name"}],
        patient=subject,
        property=properties or None,
    )


def _period(session: FittingSession) -> dict[str, Any] | None:
    if session.started_at is None:
        return None
    return {"start": session.started_at, "end": session.ended_at}


def _annotation(note: Note, author: Reference) -> dict[str, Any]:
    return {"text": note.text, "time": note.at, "authorReference": author}


def procedure(
    record: SessionRecord,
    subject: Reference,
    performer: Reference,
    device: Reference,
    authors: dict[int, Reference],
) -> Procedure:
    """The fitting session: who, when, in which state, on which device, and its notes."""
    session = record.report.session
    reason = session.failure if session.state == SessionState.failed else session.end_reason
    return Procedure(
        status=PROCEDURE_STATUS[session.state],
        statusReason={"text": str(reason)} if reason else None,
        code=codes.concept("synergy-fitting"),
        subject=subject,
        performedPeriod=_period(session),
        performer=[{"actor": performer}],
        focalDevice=[{"manipulated": device}],
        note=[_annotation(n, authors[n.author.id]) for n in record.notes] or None,
    )


def theta_observation(
    record: SessionRecord,
    subject: Reference,
    procedure: Reference,
    derived_from: list[Reference],
) -> Observation:
    """The accepted personalized θ (`record.accepted_theta`), with the 95 % interval and the
    verdict of the session's result, and how it was found."""
    session, result = record.report.session, record.report.result
    components = [
        {"code": codes.concept(code), "valueQuantity": codes.dimensionless(value)}
        for code, value in (
            ("theta-sd", result["sd"]),
            ("theta-lower-95", result["lower"]),
            ("theta-upper-95", result["upper"]),
        )
        if value is not None
    ]
    release = version("synergyfit")
    method = {
        "system": codes.PERSONALIZER,
        "version": release,
        "code": session.tuning,
        "display": f"{session.tuning} (SynergyFit {release})",
    }
    return Observation(
        status="final",
        category=codes.procedure_category(),
        code=codes.concept("synergy-theta"),
        subject=subject,
        partOf=[procedure],
        derivedFrom=derived_from or None,
        effectiveDateTime=session.ended_at,
        valueQuantity=codes.dimensionless(record.accepted_theta),
        component=components or None,
        interpretation=[codes.concept(result["verdict"])],
        note=[{"text": result["reason"]}],
        method={"coding": [method], "text": method["display"]},
    )


def score_observations(
    record: SessionRecord, subject: Reference, procedure: Reference
) -> list[Observation]:
    """The session's summary: mean score at its start and end, reaches scored and discarded."""
    report = record.report
    common = {
        "status": "final" if report.session.state in ENDED else "preliminary",
        "category": codes.procedure_category(),
        "subject": subject,
        "partOf": [procedure],
        "effectivePeriod": _period(report.session),
    }
    means = zip(("score-mean-first-10", "score-mean-last-10"), report.mean_scores, strict=True)
    counts = (("scored-reaches", len(report.scored)), ("discarded-reaches", len(report.discarded)))
    return [
        Observation(code=codes.concept(code), valueQuantity=codes.score(mean), **common)
        for code, mean in means
        if mean is not None
    ] + [
        Observation(code=codes.concept(code), valueInteger=count, **common)
        for code, count in counts
    ]


def report_document(
    record: SessionRecord, subject: Reference, procedure: Reference
) -> DocumentReference:
    """The session report, its PDF inline (base64) with its size and SHA-1."""
    report = record.report
    generated = report.provenance.generated_at
    return DocumentReference(
        status="current",
        docStatus="final" if report.session.state in ENDED else "preliminary",
        type=codes.PROCEDURE_NOTE,
        subject=subject,
        date=generated,
        description=f"SynergyFit session {report.session.id} report ({report.provenance.clinic})",
        content=[
            {
                "attachment": {
                    "contentType": "application/pdf",
                    "data": base64.b64encode(record.pdf),
                    "size": len(record.pdf),
                    "hash": base64.b64encode(hashlib.sha1(record.pdf).digest()),
                    "title": f"synergyfit-session-{report.session.id}.pdf",
                    "creation": generated,
                }
            }
        ],
        context={"period": _period(report.session), "related": [procedure]},
    )
