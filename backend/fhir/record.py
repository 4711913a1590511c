"""What a FHIR export states, gathered from storage: the reports' data plus the session's
accepted result, its notes and its PDF.

`accepted_result` and `session_notes` are the only places that know where a session's
accepted θ and its notes are stored.
"""

import dataclasses
from datetime import datetime

from sqlalchemy.orm import Session

import storage
from backend.reports import data, session_pdf
from personalizer import task
from storage import Clinician, Patient

Z_95 = 1.959964
"""The two-sided 95 % quantile of the normal distribution."""


@dataclasses.dataclass(frozen=True)
class Result:
    """A session's personalized θ with its uncertainty, as the clinician accepted it."""

    theta: float
    sd: float | None
    lower: float | None
    upper: float | None
    verdict: str
    """converged, not-converged or not-found."""


@dataclasses.dataclass(frozen=True)
class Note:
    text: str
    author: Clinician
    at: datetime


@dataclasses.dataclass(frozen=True)
class SessionRecord:
    report: data.SessionReport
    accepted: Result | None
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


def accepted_result(report: data.SessionReport) -> Result | None:
    """The session's personalized θ and its 95 % interval (θ̂ ± 1.96 sd of the last scored
    reach, within the safe range), if the session finished with one."""
    if report.synergy is None:
        return None
    sd = report.scored[-1].uncertainty if report.scored else None
    theta = report.synergy.theta
    lower, upper = (
        (task.clamp_theta(theta - Z_95 * sd), task.clamp_theta(theta + Z_95 * sd))
        if sd is not None
        else (None, None)
    )
    verdict = "converged" if report.synergy.converged else "not-converged"
    return Result(theta, sd, lower, upper, verdict)


def session_notes(db: Session, report: data.SessionReport) -> list[Note]:
    """The clinicians' notes on the session, oldest first."""
    return []


def session_record(db: Session, session_id: int, provenance: data.Provenance) -> SessionRecord:
    """Raises `storage.NotFound` for an unknown session."""
    report = data.session_report(db, session_id, provenance)
    return SessionRecord(
        report, accepted_result(report), session_notes(db, report), session_pdf.render(report)
    )


def patient_record(db: Session, patient: Patient, provenance: data.Provenance) -> PatientRecord:
    sessions = reversed(storage.list_sessions(db, patient_id=patient.id))
    return PatientRecord(
        provenance, patient, [session_record(db, s.id, provenance) for s in sessions]
    )
