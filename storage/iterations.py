"""Iterations: one row per reach, written together with the session's new state."""

import math
from collections.abc import Sequence

from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from storage.errors import (
    DuplicateIteration,
    IterationOutOfOrder,
    NotFound,
    StorageError,
    WrongState,
)
from storage.models import FittingSession, Iteration, SessionState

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


def record_iteration(db: Session, iteration: Iteration, *, next_theta: float) -> Iteration:
    """Store one reach and move the session on to the next, in one transaction, and commit.

    This is the one storage function that commits: the commit *is* the acknowledgement (only
    after it may θ go back to the task), and a refused write must leave nothing behind. Call
    it with nothing else pending in `db`.

    The session row gets `next_iteration = index + 1`, `theta = next_theta` and the iteration's
    `theta_hat`, `personalizer_state` and `task_state`, through an UPDATE conditioned on
    `state = running AND next_iteration = index`: of two writers of the same index, the second
    waits for the first's commit, then matches no row and is refused.

    Raises DuplicateIteration (index already stored; nothing written), IterationOutOfOrder
    (index ahead of the next expected), WrongState (session not running), NotFound,
    ValueError (a non-finite number).
    """
    if db.new or db.dirty or db.deleted:
        raise ValueError("record_iteration commits: call it with nothing else pending")
    for name in _FLOATS:
        value = getattr(iteration, name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"iteration {iteration.index}: {name} is {value}")
    if not math.isfinite(next_theta):
        raise ValueError(f"iteration {iteration.index}: next theta is {next_theta}")
    try:
        moved = db.execute(
            update(FittingSession)
            .where(
                FittingSession.id == iteration.session_id,
                FittingSession.state == SessionState.running,
                FittingSession.next_iteration == iteration.index,
            )
            .values(
                next_iteration=iteration.index + 1,
                theta=next_theta,
                theta_hat=iteration.theta_hat,
                personalizer_state=iteration.personalizer_state,
                task_state=iteration.task_state,
            )
            # the caller re-reads the row; evaluating the WHERE in Python is wasted work
            .execution_options(synchronize_session=False)
        )
        if moved.rowcount != 1:
            raise _refusal(db, iteration)
        db.add(iteration)
        db.commit()
    except IntegrityError as error:
        db.rollback()
        # Only reachable if a row was written around this function; the unique constraint
        # still keeps the index single.
        if get_iteration(db, iteration.session_id, iteration.index) is not None:
            raise DuplicateIteration(iteration.session_id, iteration.index) from error
        raise
    except BaseException:
        db.rollback()
        raise
    return iteration


def _refusal(db: Session, iteration: Iteration) -> StorageError:
    session = db.get(FittingSession, iteration.session_id, populate_existing=True)
    if session is None:
        return NotFound("session", iteration.session_id)
    # A resent reach is a duplicate even after the session ended: the caller can still answer
    # it with what was stored.
    if iteration.index < session.next_iteration:
        return DuplicateIteration(iteration.session_id, iteration.index)
    if session.state != SessionState.running:
        return WrongState(iteration.session_id, session.state, "record an iteration")
    return IterationOutOfOrder(iteration.session_id, iteration.index, session.next_iteration)


def get_iteration(db: Session, session_id: int, index: int) -> Iteration | None:
    return db.scalars(
        select(Iteration).where(Iteration.session_id == session_id, Iteration.index == index)
    ).first()


def list_iterations(db: Session, session_id: int) -> Sequence[Iteration]:
    return db.scalars(
        select(Iteration).where(Iteration.session_id == session_id).order_by(Iteration.index)
    ).all()
