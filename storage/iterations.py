"""Iterations: one row per reach, written together with the session's new state."""

import math
from collections.abc import Mapping, Sequence
from typing import Any

from sqlalchemy import bindparam, insert, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from storage import notify
from storage.errors import (
    DuplicateIteration,
    IterationOutOfOrder,
    NotFound,
    StorageError,
    WrongState,
)
from storage.models import FittingSession, Iteration, SessionState
from storage.types import EncodedJSON

_FLOATS = (
    "theta",
    "theta_hat",
    "score",
    "end_error_cm",
    "reach_time_s",
    "filtered_score",
    "gradient",
    "curvature",
    "uncertainty",
)

_sessions = FittingSession.__table__
_MOVE_ON = (
    update(_sessions)
    .where(
        _sessions.c.id == bindparam("session_id"),
        _sessions.c.state == SessionState.running,
        _sessions.c.next_iteration == bindparam("index"),
    )
    .values(
        next_iteration=bindparam("index") + 1,
        theta=bindparam("next_theta"),
        theta_hat=bindparam("next_theta_hat"),
        personalizer_state=bindparam("next_personalizer_state", type_=EncodedJSON()),
        task_state=bindparam("next_task_state", type_=EncodedJSON()),
    )
)
_INSERT = insert(Iteration.__table__)


def record_iteration(
    db: Session,
    iteration: Mapping[str, Any],
    *,
    next_theta: float,
    personalizer_state: str,
    task_state: str | None = None,
    announce: str | None = None,
) -> None:
    """Store one reach and move the session on to the next, in one transaction, and commit.

    This is the one storage function that commits: the commit *is* the acknowledgement (only
    after it may θ go back to the task), and a refused write must leave nothing behind. Call
    it with nothing else pending in `db`.

    `iteration` holds the row's column values. The session row gets `next_iteration = index +
    1`, `theta = next_theta`, the iteration's `theta_hat`, and `personalizer_state` and
    `task_state` (JSON text, encoded once by the caller), through an UPDATE conditioned on
    `state = running AND next_iteration = index`: of two writers of the same index, the second
    waits for the first's commit, then matches no row and is refused. `announce` is a message
    for the other server processes, delivered with the commit (`storage.notify`).

    Raises DuplicateIteration (index already stored; nothing written), IterationOutOfOrder
    (index ahead of the next expected), WrongState (session not running), NotFound,
    ValueError (a non-finite number).
    """
    if db.new or db.dirty or db.deleted:
        raise ValueError("record_iteration commits: call it with nothing else pending")
    index = iteration["index"]
    for name in _FLOATS:
        value = iteration.get(name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"iteration {index}: {name} is {value}")
    if not math.isfinite(next_theta):
        raise ValueError(f"iteration {index}: next theta is {next_theta}")
    connection = db.connection()
    try:
        moved = connection.execute(
            _MOVE_ON,
            {
                "session_id": iteration["session_id"],
                "index": index,
                "next_theta": next_theta,
                "next_theta_hat": iteration["theta_hat"],
                "next_personalizer_state": personalizer_state,
                "next_task_state": task_state,
            },
        )
        if moved.rowcount != 1:
            raise _refusal(db, iteration["session_id"], index)
        connection.execute(_INSERT, dict(iteration))
        if announce is not None:
            notify.announce(connection, announce)
        db.commit()
    except IntegrityError as error:
        db.rollback()
        # Only reachable if a row was written around this function; the unique constraint
        # still keeps the index single.
        if get_iteration(db, iteration["session_id"], index) is not None:
            raise DuplicateIteration(iteration["session_id"], index) from error
        raise
    except BaseException:
        db.rollback()
        raise


def _refusal(db: Session, session_id: int, index: int) -> StorageError:
    session = db.get(FittingSession, session_id, populate_existing=True)
    if session is None:
        return NotFound("session", session_id)
    # A resent reach is a duplicate even after the session ended: the caller can still answer
    # it with what was stored.
    if index < session.next_iteration:
        return DuplicateIteration(session_id, index)
    if session.state != SessionState.running:
        return WrongState(session_id, session.state, "record an iteration")
    return IterationOutOfOrder(session_id, index, session.next_iteration)


def get_iteration(db: Session, session_id: int, index: int) -> Iteration | None:
    return db.scalars(
        select(Iteration).where(Iteration.session_id == session_id, Iteration.index == index)
    ).first()


def list_iterations(db: Session, session_id: int) -> Sequence[Iteration]:
    return db.scalars(
        select(Iteration).where(Iteration.session_id == session_id).order_by(Iteration.index)
    ).all()
