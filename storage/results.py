"""A session's result and the clinician's decision on it; the patient's personalized synergy.

A result becomes the patient's personalized synergy only when a clinician accepts it: the
accepted θ is a new `PersonalizedSynergy` row, and the newest such row not revoked is the
patient's θ. Accepting and rejecting are conditional UPDATEs (`... WHERE state = finished
AND accepted IS NULL`), so a result is decided once; revoking an acceptance is one too
(`... WHERE revoked_at IS NULL`), so it is revoked once, and the patient's θ is the one
accepted before it again. Each decision is a `Signature` in the same transaction. Add and
flush, never commit.
"""

from collections.abc import Sequence

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from storage.errors import AlreadyDecided, NotAccepted, NotFound, TooManyNotes, WrongState
from storage.models import (
    FittingSession,
    PersonalizedSynergy,
    SessionNote,
    SessionState,
    Signature,
    Signed,
)
from storage.types import utcnow


def meaning(action: Signed, theta: float | None) -> str:
    """The sentence a clinician signs for a decision."""
    if action == Signed.accept:
        return f"accepted θ = {theta:.3f} as the patient's personalized θ"
    if action == Signed.reject:
        return "rejected: the result is not the patient's θ"
    return f"revoked the acceptance of θ = {theta:.3f}: it is no longer the patient's θ"


def _sign(
    db: Session,
    session_id: int,
    clinician_id: int,
    action: Signed,
    *,
    theta: float | None = None,
    reason: str | None = None,
    override: bool = False,
) -> Signature:
    signature = Signature(
        session_id=session_id,
        clinician_id=clinician_id,
        action=action,
        meaning=meaning(action, theta),
        reason=reason,
        override=override,
        theta=theta,
    )
    db.add(signature)
    return signature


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
    db: Session,
    session_id: int,
    clinician_id: int,
    theta: float,
    *,
    reason: str | None = None,
    override: bool = False,
) -> PersonalizedSynergy:
    """The finished session's result accepted at `theta`, signed: the patient's new synergy.
    `override` with its `reason`: accepted although its verdict was not converged."""
    session = _decide(db, session_id, clinician_id, accepted=True)
    _sign(
        db, session_id, clinician_id, Signed.accept, theta=theta, reason=reason, override=override
    )
    synergy = PersonalizedSynergy(
        patient_id=session.patient_id,
        session_id=session_id,
        theta=theta,
        accepted_by_id=clinician_id,
    )
    db.add(synergy)
    db.flush()
    return synergy


def reject_result(db: Session, session_id: int, clinician_id: int, reason: str) -> FittingSession:
    """The finished session's result stays on the session and never becomes the patient's."""
    session = _decide(db, session_id, clinician_id, accepted=False)
    _sign(db, session_id, clinician_id, Signed.reject, reason=reason)
    db.flush()
    return session


def revoke_acceptance(
    db: Session, session_id: int, clinician_id: int, reason: str
) -> PersonalizedSynergy:
    """Undo the acceptance of the session's result, signed: its θ stays in the history and
    is no longer the patient's (`NotAccepted` when there is none, or it was revoked)."""
    moved = db.execute(
        update(PersonalizedSynergy)
        .where(
            PersonalizedSynergy.session_id == session_id,
            PersonalizedSynergy.revoked_at.is_(None),
        )
        .values(revoked_at=utcnow())
    )
    synergy = db.scalars(
        select(PersonalizedSynergy)
        .where(PersonalizedSynergy.session_id == session_id)
        .execution_options(populate_existing=True)
    ).first()
    if moved.rowcount != 1 or synergy is None:
        raise NotAccepted(session_id, revoked=synergy is not None)
    _sign(db, session_id, clinician_id, Signed.revoke, theta=synergy.theta, reason=reason)
    db.flush()
    return synergy


def signatures_of(db: Session, session_id: int) -> Sequence[Signature]:
    """The session's signed decisions, oldest first."""
    return db.scalars(
        select(Signature).where(Signature.session_id == session_id).order_by(Signature.id)
    ).all()


def personalized_synergies(db: Session, patient_id: int) -> Sequence[PersonalizedSynergy]:
    """The patient's accepted synergies, oldest first: the history a report shows."""
    return db.scalars(
        select(PersonalizedSynergy)
        .where(PersonalizedSynergy.patient_id == patient_id)
        .order_by(PersonalizedSynergy.created_at, PersonalizedSynergy.id)
    ).all()


def accepted_synergy(db: Session, patient_id: int) -> PersonalizedSynergy | None:
    """The patient's personalized synergy (the newest accepted and not revoked), or None."""
    return db.scalars(
        select(PersonalizedSynergy)
        .where(
            PersonalizedSynergy.patient_id == patient_id,
            PersonalizedSynergy.revoked_at.is_(None),
        )
        .order_by(PersonalizedSynergy.created_at.desc(), PersonalizedSynergy.id.desc())
    ).first()


def superseded_by(db: Session, session: FittingSession) -> int | None:
    """The session whose acceptance replaced this one's as the patient's personalized synergy
    (this one's acceptance stands, but its θ is no longer the patient's); None when this
    session's θ is the patient's, or it has no standing acceptance."""
    if not session.accepted:
        return None
    current = accepted_synergy(db, session.patient_id)
    if current is None or current.session_id == session.id:
        return None
    own = accepted_theta_of(db, session)
    return None if own is None else current.session_id


def accepted_theta_of(db: Session, session: FittingSession) -> float | None:
    """The θ accepted from this session's result, if it was and was not revoked."""
    return db.scalars(
        select(PersonalizedSynergy.theta).where(
            PersonalizedSynergy.session_id == session.id, PersonalizedSynergy.revoked_at.is_(None)
        )
    ).first()


MAX_NOTES = 100
"""Notes a session may hold: a note is a clinician's remark, and every report prints them all."""


def add_note(
    db: Session, session_id: int, clinician_id: int, text: str, reach: int | None = None
) -> SessionNote:
    """A note written when `reach` was the session's last recorded reach; `TooManyNotes`
    once the session holds `MAX_NOTES`."""
    held = db.scalar(select(func.count()).where(SessionNote.session_id == session_id))
    if held >= MAX_NOTES:
        raise TooManyNotes(f"session {session_id} holds {MAX_NOTES} notes, the most it may")
    note = SessionNote(session_id=session_id, clinician_id=clinician_id, text=text, reach=reach)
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
