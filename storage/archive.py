"""Archiving: a patient or a session leaves the usual lists and keeps every record.

`archived_at` is the only mark (who did it is in the audit log). A session is never archived
while running or paused, and an archived one cannot be started: the live session of a
patient, which blocks their next one, is always in sight. A patient with a live session is
not archived either, and an archived patient gets no new session until restored. Each
change is one conditional UPDATE, so a session's start racing its archive cannot both win.
A patient's archive racing the start of their session is checked across two rows: on
SQLite (one writer at a time) that holds too; on PostgreSQL both could pass within the same
instant, leaving an archived patient with a live session, which restoring them shows again.
"""

from sqlalchemy import exists, update
from sqlalchemy.orm import Session

from storage.errors import Archived, NotArchived, PatientHasLiveSession, WrongState
from storage.models import LIVE_STATES, FittingSession, Patient
from storage.patients import get_patient
from storage.sessions import get_session, live_session_of
from storage.types import utcnow


def archive_session(db: Session, session_id: int) -> FittingSession:
    """Archive an ended or not yet started session; `WrongState` while running or paused."""
    session = get_session(db, session_id)
    moved = db.execute(
        update(FittingSession)
        .where(
            FittingSession.id == session_id,
            FittingSession.archived_at.is_(None),
            FittingSession.state.not_in(LIVE_STATES),
        )
        .values(archived_at=utcnow())
    )
    db.refresh(session)
    if moved.rowcount != 1:
        if session.archived_at is not None:
            raise Archived("session", session_id)
        raise WrongState(session_id, session.state, "archive it (stop it first)")
    return session


def restore_session(db: Session, session_id: int) -> FittingSession:
    session = get_session(db, session_id)
    _restore(db, session)
    return session


def archive_patient(db: Session, patient_id: int) -> Patient:
    """Archive a patient (their sessions stay as they are); refused while one is live."""
    patient = get_patient(db, patient_id)
    live = exists().where(
        FittingSession.patient_id == patient_id, FittingSession.state.in_(LIVE_STATES)
    )
    moved = db.execute(
        update(Patient)
        .where(Patient.id == patient_id, Patient.archived_at.is_(None), ~live)
        .values(archived_at=utcnow())
    )
    db.refresh(patient)
    if moved.rowcount != 1:
        if patient.archived_at is not None:
            raise Archived("patient", patient_id)
        raise PatientHasLiveSession(patient_id, live_session_of(db, patient_id))
    return patient


def restore_patient(db: Session, patient_id: int) -> Patient:
    patient = get_patient(db, patient_id)
    _restore(db, patient)
    return patient


def _restore(db: Session, row: Patient | FittingSession) -> None:
    model = type(row)
    moved = db.execute(
        update(model)
        .where(model.id == row.id, model.archived_at.is_not(None))
        .values(archived_at=None)
    )
    db.refresh(row)
    if moved.rowcount != 1:
        raise NotArchived("patient" if model is Patient else "session", row.id)
