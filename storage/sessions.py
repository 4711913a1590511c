"""Fitting sessions: creation, lifecycle, device tokens and the personalized synergy at the end.

Lifecycle: created → running ⇄ paused → finished / stopped; any unfinished session can fail.
Each transition is one conditional UPDATE (`... WHERE state IN (allowed)`), so a stop and a
finish racing for the same session cannot both win. Add and flush, never commit: the caller's
use case commits (with its audit entry).
"""

import hashlib
import hmac
import secrets
from collections.abc import Sequence
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from storage.errors import NotFound, WrongState
from storage.models import FittingSession, PersonalizedSynergy, SessionState, TaskKind
from storage.patients import get_patient
from storage.types import utcnow

_OPEN = (SessionState.created, SessionState.running, SessionState.paused)
_LIVE = (SessionState.running, SessionState.paused)


def create_session(
    db: Session,
    patient_id: int,
    clinician_id: int,
    *,
    task_kind: TaskKind,
    personalizer_kind: str,
    personalizer_settings: dict[str, Any],
    personalizer_state: dict[str, Any],
    theta: float,
    theta_hat: float,
    planned_iterations: int,
    start_theta: float | None = None,
    seed: int | None = None,
    subject: dict[str, Any] | None = None,
    speed: float | None = None,
    task_state: dict[str, Any] | None = None,
) -> FittingSession:
    """A new session in state `created`, holding the personalizer's (and task's) initial state.

    `theta` is the θ of the first reach (dither included); `theta_hat` the starting estimate;
    `start_theta` where the session was asked to start (default: `theta_hat`).
    """
    get_patient(db, patient_id)
    session = FittingSession(
        patient_id=patient_id,
        clinician_id=clinician_id,
        task_kind=task_kind,
        personalizer_kind=personalizer_kind,
        personalizer_settings=personalizer_settings,
        personalizer_state=personalizer_state,
        theta=theta,
        theta_hat=theta_hat,
        start_theta=theta_hat if start_theta is None else start_theta,
        planned_iterations=planned_iterations,
        seed=seed,
        subject=subject,
        speed=speed,
        task_state=task_state,
    )
    db.add(session)
    db.flush()
    return session


def get_session(db: Session, session_id: int) -> FittingSession:
    session = db.get(FittingSession, session_id)
    if session is None:
        raise NotFound("session", session_id)
    return session


def list_sessions(
    db: Session, *, patient_id: int | None = None, states: Sequence[SessionState] | None = None
) -> Sequence[FittingSession]:
    """Newest first. `states=(running, paused)` is what a restarted service resumes."""
    query = select(FittingSession).order_by(FittingSession.id.desc())
    if patient_id is not None:
        query = query.where(FittingSession.patient_id == patient_id)
    if states is not None:
        query = query.where(FittingSession.state.in_(states))
    return db.scalars(query).all()


def _transition(
    db: Session,
    session_id: int,
    action: str,
    allowed: Sequence[SessionState],
    **values: Any,
) -> FittingSession:
    moved = db.execute(
        update(FittingSession)
        .where(FittingSession.id == session_id, FittingSession.state.in_(allowed))
        .values(**values)
    )
    session = db.get(FittingSession, session_id, populate_existing=True)
    if session is None:
        raise NotFound("session", session_id)
    if moved.rowcount != 1:
        raise WrongState(session_id, session.state, action)
    return session


def start_session(db: Session, session_id: int) -> FittingSession:
    return _transition(
        db,
        session_id,
        "start",
        (SessionState.created,),
        state=SessionState.running,
        started_at=utcnow(),
    )


def pause_session(db: Session, session_id: int) -> FittingSession:
    return _transition(db, session_id, "pause", (SessionState.running,), state=SessionState.paused)


def resume_session(db: Session, session_id: int) -> FittingSession:
    return _transition(db, session_id, "resume", (SessionState.paused,), state=SessionState.running)


def stop_session(db: Session, session_id: int) -> FittingSession:
    """Stopped by a clinician: no personalized synergy is recorded."""
    return _transition(db, session_id, "stop", _OPEN, state=SessionState.stopped, ended_at=utcnow())


def fail_session(db: Session, session_id: int, failure: str) -> FittingSession:
    return _transition(
        db,
        session_id,
        "fail",
        _OPEN,
        state=SessionState.failed,
        failure=failure,
        ended_at=utcnow(),
    )


def finish_session(
    db: Session,
    session_id: int,
    *,
    personalized_theta: float,
    converged: bool,
    evidence: dict[str, Any],
) -> PersonalizedSynergy:
    """Finish the session and record its θ as the patient's newest personalized synergy."""
    session = _transition(
        db,
        session_id,
        "finish",
        _LIVE,
        state=SessionState.finished,
        personalized_theta=personalized_theta,
        converged=converged,
        ended_at=utcnow(),
    )
    synergy = PersonalizedSynergy(
        patient_id=session.patient_id,
        session_id=session_id,
        theta=personalized_theta,
        converged=converged,
        evidence=evidence,
    )
    db.add(synergy)
    db.flush()
    return synergy


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def issue_device_token(db: Session, session_id: int) -> str:
    """A new device token for the session, replacing any earlier one; returned once, only its
    hash is stored.

    SHA-256, not argon2: the token is 256 random bits, so slow hashing adds no protection, and
    it is checked on every reach.
    """
    token = secrets.token_urlsafe(32)
    get_session(db, session_id).device_token_hash = _digest(token)
    db.flush()
    return token


def device_token_matches(session: FittingSession, token: str) -> bool:
    expected = session.device_token_hash
    return expected is not None and hmac.compare_digest(expected, _digest(token))
