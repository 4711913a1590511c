"""Fitting sessions: creation, lifecycle, hold, and device tokens.

Lifecycle: created → running ⇄ paused → finished / stopped; any unfinished session can fail.
Each transition is one conditional UPDATE (`... WHERE state IN (allowed)`), so a stop and a
finish racing for the same session cannot both win. A patient has at most one running or
paused session: a unique partial index keeps it so across processes, and a start that would
break it is refused with the other session's id. Add and flush, never commit: the caller's
use case commits (with its audit entry).
"""

import hashlib
import hmac
import secrets
from collections.abc import Sequence
from datetime import timedelta
from typing import Any

from sqlalchemy import ColumnElement, bindparam, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from storage.errors import AnotherSessionLive, Archived, NotFound, WrongState
from storage.models import (
    LIVE_STATES,
    OPEN_STATES,
    EndReason,
    FittingSession,
    Iteration,
    Patient,
    PauseReason,
    SessionState,
    TaskKind,
)
from storage.patients import get_patient
from storage.types import utcnow


def create_session(
    db: Session,
    patient_id: int,
    clinician_id: int,
    *,
    task_kind: TaskKind,
    tuning: str,
    personalizer_settings: dict[str, Any],
    personalizer_state: dict[str, Any],
    theta: float,
    theta_hat: float,
    planned_iterations: int,
    safe_range: tuple[float, float, float],
    start_theta: float | None = None,
    seed: int | None = None,
    subject: dict[str, Any] | None = None,
    speed: float | None = None,
    task_state: dict[str, Any] | None = None,
    stop_when_confident: bool = False,
    prior_session_id: int | None = None,
) -> FittingSession:
    """A new session in state `created`, holding the personalizer's (and task's) initial state.

    `theta` is the θ of the first reach (dither included); `theta_hat` the starting estimate;
    `start_theta` where the session was asked to start (default: `theta_hat`);
    `safe_range` (theta_min, theta_max, max_step) the session's range and step.
    `AnotherSessionLive` while the patient has a running or paused session: a new one could
    not start before it ends, and would only wait as a stray (an imported session, finished
    at once and never live, is the exception).
    """
    if get_patient(db, patient_id).archived_at is not None:
        raise Archived("patient", patient_id, "give them a new session")
    other = None if task_kind == TaskKind.imported else live_session_of(db, patient_id)
    if other is not None:
        raise AnotherSessionLive(None, other)
    session = FittingSession(
        patient_id=patient_id,
        clinician_id=clinician_id,
        task_kind=task_kind,
        tuning=tuning,
        personalizer_settings=personalizer_settings,
        personalizer_state=personalizer_state,
        theta=theta,
        theta_hat=theta_hat,
        start_theta=theta_hat if start_theta is None else start_theta,
        theta_min=safe_range[0],
        theta_max=safe_range[1],
        max_step=safe_range[2],
        planned_iterations=planned_iterations,
        seed=seed,
        subject=subject,
        speed=speed,
        task_state=task_state,
        stop_when_confident=stop_when_confident,
        prior_session_id=prior_session_id,
    )
    db.add(session)
    db.flush()
    return session


def get_session(db: Session, session_id: int, *, clinic_id: int | None = None) -> FittingSession:
    """The session; `NotFound` too when `clinic_id` is given and its patient is elsewhere."""
    session = db.get(FittingSession, session_id)
    if session is None or (
        clinic_id is not None and db.get_one(Patient, session.patient_id).clinic_id != clinic_id
    ):
        raise NotFound("session", session_id)
    return session


def list_sessions(
    db: Session,
    *,
    patient_id: int | None = None,
    states: Sequence[SessionState] | None = None,
    archived: bool | None = None,
    before: int | None = None,
    limit: int | None = None,
) -> Sequence[FittingSession]:
    """Newest first. `states=(running, paused)` is what a restarted service resumes;
    `archived` False leaves archived sessions out (True: only them; None: all); the first
    `limit` older than session `before` (a page)."""
    query = select(FittingSession).order_by(FittingSession.id.desc()).limit(limit)
    if before is not None:
        query = query.where(FittingSession.id < before)
    if patient_id is not None:
        query = query.where(FittingSession.patient_id == patient_id)
    if states is not None:
        query = query.where(FittingSession.state.in_(states))
    if archived is not None:
        query = query.where(FittingSession.archived_at.is_not(None) == archived)
    return db.scalars(query).all()


def _transition(
    db: Session,
    session_id: int,
    action: str,
    allowed: Sequence[SessionState],
    *conditions: ColumnElement[bool],
    **values: Any,
) -> FittingSession:
    moved = db.execute(
        update(FittingSession)
        .where(FittingSession.id == session_id, FittingSession.state.in_(allowed), *conditions)
        .values(**values)
    )
    session = db.get(FittingSession, session_id, populate_existing=True)
    if session is None:
        raise NotFound("session", session_id)
    if moved.rowcount != 1:
        raise WrongState(session_id, session.state, action)
    return session


def live_session_of(db: Session, patient_id: int) -> int | None:
    """The id of the patient's running or paused session, if there is one."""
    return db.scalars(
        select(FittingSession.id).where(
            FittingSession.patient_id == patient_id, FittingSession.state.in_(LIVE_STATES)
        )
    ).first()


def start_session(db: Session, session_id: int) -> FittingSession:
    """Start a created session; `AnotherSessionLive` while the patient has another one live,
    `Archived` when the session or its patient is archived."""
    session = get_session(db, session_id)
    patient_id = session.patient_id
    if session.archived_at is not None:
        raise Archived("session", session_id, "start it")
    if db.get_one(Patient, patient_id).archived_at is not None:
        raise Archived("patient", patient_id, "start their session")
    other = live_session_of(db, patient_id)
    if other is not None and other != session_id:
        raise AnotherSessionLive(session_id, other)
    try:
        return _transition(
            db,
            session_id,
            "start",
            (SessionState.created,),
            FittingSession.archived_at.is_(None),
            state=SessionState.running,
            started_at=utcnow(),
        )
    except IntegrityError:  # another process started one between the check and the write
        db.rollback()
        raise AnotherSessionLive(session_id, live_session_of(db, patient_id)) from None


def pause_session(
    db: Session, session_id: int, reason: PauseReason | None = None
) -> FittingSession:
    """Paused by a clinician (`reason` None) or by the service, which says why."""
    return _transition(
        db,
        session_id,
        "pause",
        (SessionState.running,),
        state=SessionState.paused,
        pause_reason=reason,
    )


def resume_session(
    db: Session, session_id: int, paused_for: PauseReason | None = None
) -> FittingSession:
    """Running again; with `paused_for`, only a session the service paused for that reason
    (else `WrongState`)."""
    reason = () if paused_for is None else (FittingSession.pause_reason == paused_for,)
    return _transition(
        db,
        session_id,
        "resume",
        (SessionState.paused,),
        *reason,
        state=SessionState.running,
        pause_reason=None,
    )


def finish_session(
    db: Session, session_id: int, *, end_reason: EndReason, result: dict[str, Any]
) -> FittingSession:
    """Finished: its plan (`planned`) or its confidence (`confident`) ended it. The result
    stays on the session until a clinician accepts it."""
    if end_reason not in (EndReason.planned, EndReason.confident):
        raise ValueError(f"a session does not finish as {end_reason}")
    return _end(db, session_id, "finish", LIVE_STATES, SessionState.finished, end_reason, result)


def finish_imported(
    db: Session,
    session_id: int,
    reaches: Sequence[dict[str, Any]],
    result: dict[str, Any],
) -> FittingSession:
    """A created session of task `imported` given its reaches (iteration rows' columns, in
    order) and finished at once with the `result` they make. It was never running: it holds
    a recording, and no reach, start or hold ever changes it."""
    now = utcnow()
    db.add_all(
        Iteration(session_id=session_id, index=k, received_at=now, **reach)
        for k, reach in enumerate(reaches, start=1)
    )
    db.flush()
    return _transition(
        db,
        session_id,
        "finish",
        (SessionState.created,),
        FittingSession.task_kind == TaskKind.imported,
        state=SessionState.finished,
        next_iteration=len(reaches) + 1,
        started_at=now,
        ended_at=now,
        end_reason=EndReason.planned,
        result=result,
    )


def stop_session(
    db: Session,
    session_id: int,
    *,
    end_reason: EndReason = EndReason.stopped,
    result: dict[str, Any] | None = None,
) -> FittingSession:
    """Stopped before its plan: by a clinician, or after too many failed reaches."""
    if end_reason not in (EndReason.stopped, EndReason.too_many_failed_reaches):
        raise ValueError(f"a session is not stopped as {end_reason}")
    return _end(db, session_id, "stop", OPEN_STATES, SessionState.stopped, end_reason, result)


def _end(
    db: Session,
    session_id: int,
    action: str,
    allowed: Sequence[SessionState],
    state: SessionState,
    end_reason: EndReason,
    result: dict[str, Any] | None,
) -> FittingSession:
    return _transition(
        db,
        session_id,
        action,
        allowed,
        state=state,
        end_reason=end_reason,
        result=result,
        held_theta=None,
        ended_at=utcnow(),
    )


def hold_theta(db: Session, session_id: int, theta: float | None) -> FittingSession:
    """Hold θ at `theta` (None: release it); only while running or paused."""
    return _transition(
        db,
        session_id,
        "hold θ" if theta is not None else "release θ",
        LIVE_STATES,
        held_theta=theta,
    )


def fail_session(db: Session, session_id: int, failure: str) -> FittingSession:
    return _transition(
        db,
        session_id,
        "fail",
        OPEN_STATES,
        state=SessionState.failed,
        failure=failure,
        ended_at=utcnow(),
    )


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


_sessions = FittingSession.__table__
_TOKEN_HASH = select(_sessions.c.device_token_hash).where(_sessions.c.id == bindparam("session_id"))


def device_token_matches(db: Session, session_id: int, token: str) -> bool:
    """Whether `token` is the session's current device token (False for a missing session).
    One column read by Core."""
    expected = db.connection().execute(_TOKEN_HASH, {"session_id": session_id}).scalar()
    return token_hash_matches(expected, token)


def token_hash_matches(expected: str | None, token: str) -> bool:
    """Whether `token` is the one whose digest is `expected` (None: no token was issued)."""
    return expected is not None and hmac.compare_digest(expected, _digest(token))


# --- leases: which server process drives each simulated session ---------------------------------

_SIMULATED_RUNNING = (
    FittingSession.state == SessionState.running,
    FittingSession.task_kind != TaskKind.connected,
)


def claim_simulations(
    db: Session, driver: str, lease_s: float, session_id: int | None = None
) -> list[int]:
    """Take the lease of running simulated sessions nobody drives (no lease, or an expired
    one), or only of `session_id`; their ids. Commits.

    Of two processes claiming at once, the database gives each session to one: the second
    UPDATE waits for the first's row lock, then no longer matches.
    """
    now = utcnow()
    query = (
        update(FittingSession)
        .where(
            *_SIMULATED_RUNNING,
            or_(FittingSession.driver.is_(None), FittingSession.lease_expires_at < now),
        )
        .values(driver=driver, lease_expires_at=now + timedelta(seconds=lease_s))
        .returning(FittingSession.id)
        .execution_options(synchronize_session=False)
    )
    if session_id is not None:
        query = query.where(FittingSession.id == session_id)
    claimed = list(db.scalars(query))
    db.commit()
    return claimed


def renew_leases(db: Session, driver: str, lease_s: float) -> list[int]:
    """Extend `driver`'s leases; the ids of the sessions it still holds. Commits."""
    held = list(
        db.scalars(
            update(FittingSession)
            .where(FittingSession.driver == driver)
            .values(lease_expires_at=utcnow() + timedelta(seconds=lease_s))
            .returning(FittingSession.id)
            .execution_options(synchronize_session=False)
        )
    )
    db.commit()
    return held


def release_leases(db: Session, driver: str, session_ids: Sequence[int] | None = None) -> None:
    """Give up `driver`'s leases (of `session_ids`, else all): another process may take them
    at once. Commits."""
    query = (
        update(FittingSession)
        .where(FittingSession.driver == driver)
        .values(driver=None, lease_expires_at=None)
        .execution_options(synchronize_session=False)
    )
    if session_ids is not None:
        query = query.where(FittingSession.id.in_(session_ids))
    db.execute(query)
    db.commit()
