"""Iterations: one row per reach, written together with the session's new state."""

import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.dialects import postgresql
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, undefer

from storage import dbapi, notify
from storage.errors import (
    DuplicateIteration,
    IterationOutOfOrder,
    NotFound,
    StorageError,
    WrongState,
)
from storage.models import EndReason, Iteration, SessionState
from storage.types import utcnow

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

_COLUMNS = ("session_id", "index", *_FLOATS, "discarded", "held", "mode", "trajectory")
_COLUMNS += ("lsl_clock", "received_at")
_JSON = ("lsl_clock",)


def _as_json(name: str, dialect: str) -> str:
    return f"CAST(:{name} AS JSON)" if dialect == "postgresql" else f":{name}"


_MOVE_ON = """
UPDATE fitting_sessions SET next_iteration = next_iteration + 1, theta = :next_theta,
  theta_hat = :next_theta_hat, personalizer_state = {state}, task_state = {task_state}
WHERE id = :session_id AND state = 'running' AND next_iteration = :index"""


def _typed(column: str) -> str:
    """A parameter cast to its column's type (PostgreSQL: an INSERT ... SELECT does not
    give its parameters their columns' types); a length is left to the column to check."""
    kind = Iteration.__table__.c[column].type.compile(dialect=postgresql.dialect())
    return f"CAST(:{column} AS {kind.partition('(')[0]})"


def _statements(dialect: str) -> dict[str, str]:
    """The reach's write (`dbapi`): on SQLite the conditional UPDATE of the session and the
    INSERT of the iteration; on PostgreSQL both in one statement (``store``, and
    ``store_announced`` with the reach's announcement), one round trip that stores the row only
    if the UPDATE matched, and needs no transaction of its own. Then the session's end and its
    audit entry, for a reach that ends it (on PostgreSQL with the end's announcement)."""
    move_on = _MOVE_ON.format(
        state=_as_json("state", dialect), task_state=_as_json("task_state", dialect)
    )
    columns = ", ".join(f'"{c}"' for c in _COLUMNS)
    end = f"""
UPDATE fitting_sessions SET state = :state, end_reason = :end_reason,
  result = {_as_json("result", dialect)}, held_theta = NULL, ended_at = :at
WHERE id = :session_id"""
    audit = f"""
INSERT INTO audit_log (at, clinician_id, action, patient_id, session_id, detail)
VALUES (:at, NULL, :action, :patient_id, :session_id, {_as_json("detail", dialect)})"""
    statements = {"end": end, "audit": audit}
    if dialect == "postgresql":
        typed = ", ".join(_as_json(c, dialect) if c in _JSON else _typed(c) for c in _COLUMNS)
        store = f"""
WITH moved AS ({move_on} RETURNING id),
stored AS (INSERT INTO iterations ({columns}) SELECT {typed} FROM moved RETURNING id)"""
        statements["store"] = f"{store}\nSELECT id FROM stored"
        statements["store_announced"] = f"{store}\nSELECT {notify.NOTIFY_CALL} FROM stored"
    else:
        values = ", ".join(f":{c}" for c in _COLUMNS)
        statements["move_on"] = move_on
        statements["insert"] = f"INSERT INTO iterations ({columns}) VALUES ({values})"
    return {name: dbapi.sql(statement, dialect) for name, statement in statements.items()}


_STATEMENTS = {dialect: _statements(dialect) for dialect in ("sqlite", "postgresql")}


@dataclasses.dataclass(frozen=True)
class Ending:
    """The end a reach brings to its session, stored in the reach's own transaction: the
    session's new state, why, its result and the audit entry that says so (JSON text, encoded
    by the caller)."""

    state: SessionState
    end_reason: EndReason
    result: str
    patient_id: int
    action: str
    detail: str
    at: datetime
    """When it ended (the session's `ended_at` and the audit entry's time)."""
    announce: str | None = None
    """The session's end told to the other server processes with the commit, after the
    reach's own announcement (`storage.notify`)."""


@dataclasses.dataclass(frozen=True)
class Recording:
    """One reach to store: the iteration row's column values and the session's new state.

    The session row gets `next_iteration = index + 1`, `theta = next_theta`, the iteration's
    `theta_hat`, and `personalizer_state` and `task_state` (JSON text, encoded once by the
    caller). `announce` is a message for the other server processes, delivered with the
    commit (`storage.notify`).
    """

    iteration: Mapping[str, Any]
    next_theta: float
    personalizer_state: str
    task_state: str | None = None
    announce: str | None = None
    ending: Ending | None = None
    """The session ends with this reach (`Ending`), in the same transaction."""
    trajectory: bytes | None = dataclasses.field(init=False)
    """The iteration's trajectory packed (`storage.trajectories`), when the recording is made:
    in the caller's thread, not in the writer's turn."""

    def __post_init__(self) -> None:
        from storage import trajectories  # numpy, imported once a reach is recorded (`types`)

        packed = trajectories.pack(self.iteration.get("trajectory"))
        object.__setattr__(self, "trajectory", packed)


def record_iteration(db: Session | dbapi.Raw, recording: Recording) -> None:
    """Store one reach and move the session on to the next, in one transaction, and commit.

    Unlike the other storage functions it commits (as `record_iterations` does): the commit
    *is* the acknowledgement (only after it may θ go back to the task), and a refused write
    must leave nothing behind. Call it with nothing else pending in `db` (a Session, or a
    pooled connection of its own, `dbapi.connect`).

    The session row moves on through an UPDATE conditioned on `state = running AND
    next_iteration = index`: of two writers of the same index, the second waits for the
    first's commit, then matches no row and is refused.

    Raises DuplicateIteration (index already stored; nothing written), IterationOutOfOrder
    (index ahead of the next expected), WrongState (session not running), NotFound,
    ValueError (a non-finite number).
    """
    (refusal,) = record_iterations(db, [recording])
    if refusal is not None:
        raise refusal


def record_iterations(
    db: Session | dbapi.Raw, recordings: Sequence[Recording]
) -> list[Exception | None]:
    """Store several reaches (of different sessions) in one transaction and one commit: a
    group commit, so reaches that queue for the writer's turn (`backend.live.gate`) share one
    fsync. On PostgreSQL their writes go in one pipeline, one round trip for all.

    Each reach is refused or stored on its own, as `record_iteration` would: the answer is
    each one's refusal, None for a stored one. A refused reach writes nothing (its
    conditional UPDATE matched no row). Storage trouble (a locked database, a full disk)
    rolls back all of them and is raised.
    """
    if isinstance(db, Session) and (db.new or db.dirty or db.deleted):
        raise ValueError("record_iterations commits: call it with nothing else pending")
    refusals: list[Exception | None] = [_not_finite(r) for r in recordings]
    refused_indices: list[int] = []
    dialect = dbapi.dialect_name(db)
    try:
        with dbapi.cursor(db) as cursor:
            if len(recordings) > 1 or any(r.ending is not None for r in recordings):
                dbapi.begin(db, cursor)  # more than one statement: they commit together
            writing = [at for at, refusal in enumerate(refusals) if refusal is None]
            stored = _store_all(cursor, [recordings[at] for at in writing], dialect)
            for at, was_stored in zip(writing, stored, strict=True):
                recording = recordings[at]
                if not was_stored:
                    refused_indices.append(at)
                elif recording.ending is not None:
                    _end(cursor, recording.iteration["session_id"], recording.ending, dialect)
        db.commit()
    except IntegrityError:
        db.rollback()
        # Only reachable if a row was written around these functions; the unique constraint
        # still keeps the index single. Each on its own again, to refuse only the culprit.
        if len(recordings) > 1:
            return [_alone(db, r) for r in recordings]
        session_id, index = recordings[0].iteration["session_id"], recordings[0].iteration["index"]
        if not _stored(db, session_id, index):
            raise
        return [DuplicateIteration(session_id, index)]
    except BaseException:
        db.rollback()
        raise
    for at in refused_indices:
        iteration = recordings[at].iteration
        refusals[at] = _refusal(db, iteration["session_id"], iteration["index"])
    return refusals


def _store_all(cursor: Any, recordings: Sequence[Recording], dialect: str) -> list[bool]:
    """Each reach's write (`_store`): whether each was stored. On PostgreSQL several reaches
    announced alike go in one pipeline: one round trip for all of them, not one each."""
    same = len({r.announce is None for r in recordings}) == 1
    if dialect != "postgresql" or len(recordings) < 2 or not same:
        return [_store(cursor, recording, dialect) for recording in recordings]
    announced = recordings[0].announce is not None
    statement = _STATEMENTS[dialect]["store_announced" if announced else "store"]
    cursor.executemany(statement, [_parameters(r, dialect) for r in recordings], returning=True)
    stored = []
    while True:
        stored.append(cursor.rowcount == 1)
        if not cursor.nextset():
            return stored


def _moved(recording: Recording) -> dict[str, Any]:
    """The values of the session's conditional UPDATE."""
    iteration = recording.iteration
    return {
        "session_id": iteration["session_id"],
        "index": iteration["index"],
        "next_theta": recording.next_theta,
        "next_theta_hat": iteration["theta_hat"],
        "state": recording.personalizer_state,
        "task_state": recording.task_state,
    }


def _parameters(recording: Recording, dialect: str) -> dict[str, Any]:
    """The values of PostgreSQL's one statement of a reach (`_store`)."""
    return _moved(recording) | _values(recording, dialect) | {"payload": recording.announce}


def _store(cursor: Any, recording: Recording, dialect: str) -> bool:
    """The reach's conditional UPDATE and its INSERT (and its announcement): whether the
    session was where the reach says (else nothing is written)."""
    statements = _STATEMENTS[dialect]
    if dialect == "postgresql":
        name = "store" if recording.announce is None else "store_announced"
        cursor.execute(statements[name], _parameters(recording, dialect))
        return cursor.rowcount == 1
    cursor.execute(statements["move_on"], _moved(recording))
    if cursor.rowcount != 1:
        return False
    cursor.execute(statements["insert"], _values(recording, dialect))
    return True


def _end(cursor: Any, session_id: int, ending: Ending, dialect: str) -> None:
    statements = _STATEMENTS[dialect]
    at = dbapi.time_param(ending.at, dialect)
    cursor.execute(
        statements["end"],
        {
            "session_id": session_id,
            "state": ending.state.value,
            "end_reason": ending.end_reason.value,
            "result": ending.result,
            "at": at,
        },
    )
    cursor.execute(
        statements["audit"],
        {
            "at": at,
            "action": ending.action,
            "patient_id": ending.patient_id,
            "session_id": session_id,
            "detail": ending.detail,
        },
    )
    if ending.announce is not None:
        cursor.execute(notify.RAW_NOTIFY, {"payload": ending.announce})


def _values(recording: Recording, dialect: str) -> dict[str, Any]:
    values = {c: recording.iteration.get(c) for c in _COLUMNS}
    values["trajectory"] = recording.trajectory
    values["discarded"], values["held"] = bool(values["discarded"]), bool(values["held"])
    received_at = values["received_at"] or utcnow()
    for name in _JSON:
        values[name] = dbapi.json_text(values[name])
    values["received_at"] = dbapi.time_param(received_at, dialect)
    return values


def _not_finite(recording: Recording) -> ValueError | None:
    iteration = recording.iteration
    for name in _FLOATS:
        value = iteration.get(name)
        if value is not None and not math.isfinite(value):
            return ValueError(f"iteration {iteration['index']}: {name} is {value}")
    if not math.isfinite(recording.next_theta):
        return ValueError(f"iteration {iteration['index']}: next theta is {recording.next_theta}")
    return None


def _alone(db: Session | dbapi.Raw, recording: Recording) -> Exception | None:
    try:
        record_iteration(db, recording)
    except (StorageError, ValueError) as refusal:
        return refusal
    return None


_READ_PLACE = "SELECT state, next_iteration FROM fitting_sessions WHERE id = :session_id"
_READ_STORED = 'SELECT 1 FROM iterations WHERE session_id = :session_id AND "index" = :index'
_READS = {d: (dbapi.sql(_READ_PLACE, d), dbapi.sql(_READ_STORED, d)) for d in _STATEMENTS}


def _refusal(db: Session | dbapi.Raw, session_id: int, index: int) -> StorageError:
    with dbapi.cursor(db) as cursor:
        cursor.execute(_READS[dbapi.dialect_name(db)][0], {"session_id": session_id})
        place = cursor.fetchone()
    if place is None:
        return NotFound("session", session_id)
    state, next_iteration = SessionState(place[0]), place[1]
    # A resent reach is a duplicate even after the session ended: the caller can still answer
    # it with what was stored.
    if index < next_iteration:
        return DuplicateIteration(session_id, index)
    if state != SessionState.running:
        return WrongState(session_id, state, "record an iteration")
    return IterationOutOfOrder(session_id, index, next_iteration)


def _stored(db: Session | dbapi.Raw, session_id: int, index: int) -> bool:
    with dbapi.cursor(db) as cursor:
        cursor.execute(
            _READS[dbapi.dialect_name(db)][1], {"session_id": session_id, "index": index}
        )
        return cursor.fetchone() is not None


_SCORED = """
SELECT theta_hat, uncertainty, theta, score FROM iterations
WHERE session_id = :session_id AND NOT discarded ORDER BY "index"
"""
_SCORED_READS = {dialect: dbapi.sql(_SCORED, dialect) for dialect in _STATEMENTS}


def scored_columns(db: Session | dbapi.Raw, session_id: int) -> list[list[Any]]:
    """[θ̂, its sd, the applied θ, the score] over the session's scored reaches in order (one
    raw statement: a reach that ends its session reads them before its commit)."""
    with dbapi.cursor(db) as cursor:
        cursor.execute(_SCORED_READS[dbapi.dialect_name(db)], {"session_id": session_id})
        rows = cursor.fetchall()
    return [list(column) for column in zip(*rows, strict=True)] if rows else [[], [], [], []]


_THETA = 'SELECT theta FROM iterations WHERE session_id = :session_id AND "index" = :index'
_THETA_READS = {dialect: dbapi.sql(_THETA, dialect) for dialect in _STATEMENTS}


def theta_of(db: Session | dbapi.Raw, session_id: int, index: int) -> float | None:
    """The θ reach `index` was made at (None: not stored), in one raw statement: a repeated
    reach is answered on the connection it was read on."""
    with dbapi.cursor(db) as cursor:
        cursor.execute(
            _THETA_READS[dbapi.dialect_name(db)], {"session_id": session_id, "index": index}
        )
        row = cursor.fetchone()
    return None if row is None else row[0]


def get_iteration(db: Session, session_id: int, index: int) -> Iteration | None:
    return db.scalars(
        select(Iteration).where(Iteration.session_id == session_id, Iteration.index == index)
    ).first()


def list_iterations(
    db: Session,
    session_id: int,
    *,
    after: int = 0,
    limit: int | None = None,
    trajectories: bool = False,
) -> Sequence[Iteration]:
    """By index; the first `limit` after index `after` (a page). A row's trajectory is read
    when it is first asked for, unless `trajectories` reads them all with the rows."""
    query = (
        select(Iteration)
        .where(Iteration.session_id == session_id, Iteration.index > after)
        .order_by(Iteration.index)
        .limit(limit)
    )
    if trajectories:
        query = query.options(undefer(Iteration.trajectory))
    return db.scalars(query).all()


def iteration_pages(
    db: Session, session_id: int, *, trajectories: bool = False, size: int = 200
) -> Iterator[Sequence[Iteration]]:
    """Every iteration by index, `size` at a time (what is held at once stays bounded)."""
    after = 0
    while page := list_iterations(
        db, session_id, after=after, limit=size, trajectories=trajectories
    ):
        yield page
        after = page[-1].index


def count_scored(db: Session, session_id: int) -> int:
    """The session's scored reaches (failed, repeated ones left out)."""
    return db.scalar(
        select(func.count())
        .select_from(Iteration)
        .where(Iteration.session_id == session_id, Iteration.discarded.is_(False))
    )
