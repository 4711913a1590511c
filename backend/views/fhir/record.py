"""What a FHIR export states, gathered from storage: the reports' data plus the session's
accepted result, its notes and its PDF.

`accepted_theta` and `session_notes` are the only places that know where a session's accepted
θ and its notes are stored; the θ's interval and verdict are the session's `result`.
"""

import dataclasses
from datetime import datetime

from sqlalchemy.orm import Session

import storage
from backend.views.reports import data, session_pdf
from storage import Clinician, Patient


@dataclasses.dataclass(frozen=True)
class Note:
    text: str
    author: Clinician
    at: datetime


@dataclasses.dataclass(frozen=True)
class SessionRecord:
    report: data.SessionReport
    accepted_theta: float | None
    """None unless this session's result became the patient's personalized θ."""
    notes: list[Note]
    pdf: bytes
    """The session report, as `GET /api/sessions/{id}/report.pdf` gives it."""


@dataclasses.dataclass(frozen=True)
class PatientRecord:
    provenance: data.Provenance
    patient: Patient
    sessions: list[SessionRecord]
    """Oldest first."""


def accepted_theta(report: data.SessionReport) -> float | None:
    """The θ a clinician accepted from this session (its result's, or one they chose inside
    the range the session applied); None unless it became the patient's personalized θ."""
    return report.synergy.theta if report.synergy is not None else None


def session_notes(db: Session, report: data.SessionReport) -> list[Note]:
    """The clinicians' notes on the session, oldest first."""
    authors = {c: storage.get_clinician(db, c) for c in {n.clinician_id for n, _ in report.notes}}
    return [Note(n.text, authors[n.clinician_id], n.at) for n, _ in report.notes]


def session_record(db: Session, session_id: int, provenance: data.Provenance) -> SessionRecord:
    """Raises `storage.NotFound` for an unknown session."""
    report = data.session_report(db, session_id, provenance)
    return SessionRecord(
        report, accepted_theta(report), session_notes(db, report), session_pdf.render(report)
    )


def patient_record(db: Session, patient: Patient, provenance: data.Provenance) -> PatientRecord:
    """The patient's clinical record: their sessions with a real patient (connected or
    imported); simulated practice sessions are not part of it."""
    sessions = [
        s
        for s in reversed(storage.list_sessions(db, patient_id=patient.id))
        if s.task_kind in storage.REAL_PATIENT_TASKS
    ]
    return PatientRecord(
        provenance, patient, [session_record(db, s.id, provenance) for s in sessions]
    )
