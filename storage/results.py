"""A session's result and the clinician's decision on it; the patient's personalized synergy.

A result becomes the patient's personalized synergy only when a clinician accepts it: the
accepted θ is a new `PersonalizedSynergy` row, and the newest such row is the patient's θ.
Accepting and rejecting are conditional UPDATEs (`... WHERE state = finished AND accepted
IS NULL`), so a result is decided once. Add and flush, never commit.
"""

from collections.abc import Sequence

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from storage.errors import AlreadyDecided, NotFound, WrongState
from storage.models import FittingSession, PersonalizedSynergy, SessionNote, SessionState
from storage.types import utcnow


def _decide(db: Session, session_id: int, clinician_id: int, accepted: bool) -> FittingSession:
    moved = db.execute(
        update(FittingSession)
        .where(
            FittingSession.id == session_id,
            FittingSession.state == SessionState.finished,
            FittingSession.accepted.is_(None),
        )
        .values(accepted=accepted, decided_by_id=clinician_id, decided_at=utcnow())
    )
    session = db.get(FittingSession, session_id, populate_existing=True)
    if session is None:
        raise NotFound("session", session_id)
    if moved.rowcount != 1:
        if session.state != SessionState.finished:
            raise WrongState(session_id, session.state, "accept or reject its result")
        verb = "accepted" if session.accepted else "rejected"
        raise AlreadyDecided(f"session {session_id}'s result was already {verb}")
    return session


def accept_result(
    db: Session, session_id: int, clinician_id: int, theta: float
) -> PersonalizedSynergy:
    """The finished session's result accepted at `theta`: the patient's new synergy."""
    session = _decide(db, session_id, clinician_id, accepted=True)
    synergy = PersonalizedSynergy(
        patient_id=session.patient_id,
        session_id=session_id,
        theta=theta,
        accepted_by_id=clinician_id,
    )
    db.add(synergy)
    db.flush()
    return synergy


def reject_result(db: Session, session_id: int, clinician_id: int) -> FittingSession:
    """The finished session's result stays on the session and never becomes the patient's."""
    return _decide(db, session_id, clinician_id, accepted=False)


def personalized_synergies(db: Session, patient_id: int) -> Sequence[PersonalizedSynergy]:
    """The patient's accepted synergies, oldest first: the history a report shows."""
    return db.scalars(
        select(PersonalizedSynergy)
        .where(PersonalizedSynergy.patient_id == patient_id)
        .order_by(PersonalizedSynergy.created_at, PersonalizedSynergy.id)
    ).all()


def accepted_synergy(db: Session, patient_id: int) -> PersonalizedSynergy | None:
    """The patient's personalized synergy (the newest accepted), or None."""
    return db.scalars(
        select(PersonalizedSynergy)
        .where(PersonalizedSynergy.patient_id == patient_id)
        .order_by(PersonalizedSynergy.created_at.desc(), PersonalizedSynergy.id.desc())
    ).first()


def accepted_theta_of(db: Session, session: FittingSession) -> float | None:
    """The θ accepted from this session's result, if it was."""
    return db.scalars(
        select(PersonalizedSynergy.theta).where(PersonalizedSynergy.session_id == session.id)
    ).first()


def add_note(db: Session, session_id: int, clinician_id: int, text: str) -> SessionNote:
    note = SessionNote(session_id=session_id, clinician_id=clinician_id, text=text)
    db.add(note)
    db.flush()
    return note


def list_notes(db: Session, session_id: int) -> Sequence[SessionNote]:
    """Oldest first, as they were written."""
    return db.scalars(
        select(SessionNote)
        .where(SessionNote.session_id == session_id)
        .order_by(SessionNote.at, SessionNote.id)
    ).all()
