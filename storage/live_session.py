"""A session as the live path reads it for a reach: one frozen value, whoever reads it.

`read_session` is one statement on the raw connection (`storage.dbapi`). The stored
personalizer and task states come as their JSON text, so a caller that already holds the
state a text encodes need not decode it; `failed_in_a_row` is counted in the same statement
from the session's iterations, so deciding what a reach leads to needs nothing more.
"""

import dataclasses
from collections.abc import Callable
from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from storage import dbapi
from storage.errors import NotFound
from storage.models import EndReason, SessionState, TaskKind


@dataclasses.dataclass(frozen=True, slots=True)
class LiveSession:
    """The columns of a session a reach reads, and the failed reaches it ends with."""

    id: int
    patient_id: int
    clinician_id: int
    task_kind: TaskKind
    tuning: str
    """The name of the session's tuning (`personalizer.TUNINGS`): algorithm and settings."""
    personalizer_settings: dict[str, Any]
    seed: int | None
    subject: dict[str, Any] | None
    speed: float | None
    start_theta: float
    theta_min: float
    """The session's safe range and step (`personalizer.task.SafeRange`)."""
    theta_max: float
    max_step: float
    planned_iterations: int
    state: SessionState
    failure: str | None
    created_at: datetime
    started_at: datetime | None
    ended_at: datetime | None
    next_iteration: int
    theta: float
    theta_hat: float
    personalizer_state: str
    """JSON text, as stored."""
    task_state: str | None
    """JSON text, as stored (simulated tasks)."""
    stop_when_confident: bool
    prior_session_id: int | None
    held_theta: float | None
    pause_reason: str | None
    result: dict[str, Any] | None
    end_reason: EndReason | None
    accepted: bool | None
    archived_at: datetime | None
    device_token_hash: str | None = dataclasses.field(repr=False)
    """The digest of the device token (`storage.token_hash_matches`): the reach's own check
    reads it here, in the same statement."""
    failed_in_a_row: int
    """Failed reaches since the last scored one (or since the start)."""


_ENCODED = ("personalizer_state", "task_state")
_COLUMNS = [f.name for f in dataclasses.fields(LiveSession)][:-1]
_STORED_AS = {"tuning": "personalizer_kind"}
"""Fields whose column has another name."""
_SELECTED = (f"CAST({c} AS TEXT)" if c in _ENCODED else _STORED_AS.get(c, c) for c in _COLUMNS)
_READ = f"""
SELECT {", ".join(_SELECTED)},
  next_iteration - 1 - COALESCE((
    SELECT max(iterations."index") FROM iterations
    WHERE iterations.session_id = fitting_sessions.id AND NOT iterations.discarded
  ), 0)
FROM fitting_sessions WHERE id = :session_id
"""
_READS = {dialect: dbapi.sql(_READ, dialect) for dialect in ("sqlite", "postgresql")}


def _optional(convert: Callable[[Any], Any]) -> Callable[[Any], Any]:
    return lambda value: None if value is None else convert(value)


_CONVERT: dict[str, Callable[[Any], Any]] = {
    "task_kind": TaskKind,
    "state": SessionState,
    "end_reason": _optional(EndReason),
    "personalizer_settings": dbapi.json_value,
    "subject": dbapi.json_value,
    "result": dbapi.json_value,
    "created_at": dbapi.time_value,
    "started_at": dbapi.time_value,
    "ended_at": dbapi.time_value,
    "archived_at": dbapi.time_value,
    "stop_when_confident": bool,
    "accepted": _optional(bool),
}
_CONVERTERS = [_CONVERT.get(c) for c in _COLUMNS]


def read_session(db: Session | dbapi.Raw, session_id: int) -> LiveSession:
    """The session `session_id` as the live path sees it (one raw statement,
    `storage.dbapi`); raises NotFound."""
    dialect = dbapi.dialect_name(db)
    with dbapi.cursor(db) as cursor:
        cursor.execute(_READS[dialect], {"session_id": session_id})
        row = cursor.fetchone()
    if row is None:
        raise NotFound("session", session_id)
    values = [v if f is None else f(v) for f, v in zip(_CONVERTERS, row[:-1], strict=True)]
    return LiveSession(*values, failed_in_a_row=row[-1])
