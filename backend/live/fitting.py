"""Applying one reach to a fitting session, and what the reach may end or pause.

A reach takes one straight road, whatever its source: one read of the session row → the
personalizer as its stored state says (kept warm from the previous reach) → one `update` →
one commit of the iteration row together with the session's new state
(`storage.record_iteration`; on SQLite grouped with other sessions' reaches, `backend.live.gate`)
→ a `Recorded` value: the answer (next iteration, next θ) and the events that tell the
dashboards, serialised once inside the transaction. The stored
state is the truth: a crash loses no acknowledged iteration, and any process can take the
next reach.

State is stored once: the personalizer's kind and settings are the session's
`personalizer_kind` and `personalizer_settings` columns; its stored state holds only what
changes per reach (`Personalizer.changing_state`; `resumed` puts them together again).

Exactly once: a reach for an index already stored is answered again from storage and writes
nothing; one ahead of the next expected index is refused (`IterationOutOfOrder`).

After the commit, the session may end or pause:
- *planned*: its planned scored reaches are done; *confident*: with `stop_when_confident`, the
  verdict has been converged for `verdict.CONFIRM` reaches in a row (`verdict.stop_now`);
- a runaway guard: `FAILED_IN_A_ROW` failed reaches in a row pause it for the clinician to
  look; as many failed reaches as planned scored ones stop it (`too-many-failed-reaches`).
The session's result (`personalizer.verdict`) stays on it until a clinician accepts it. It
is computed from the few columns it needs of the scored reaches (`results.scored_rows`), read
before the writer's turn (`writer`: the SQLite writer's lock, see `backend.live.gate`).
"""

import dataclasses
import json
import math
import threading
from collections import OrderedDict
from contextlib import AbstractContextManager
from types import SimpleNamespace
from typing import Any

from sqlalchemy import Row, select
from sqlalchemy.orm import Session

import personalizer
import storage
from backend.live import events, lifecycle, results
from backend.live.fanout import Event
from backend.live.gate import WriteGate
from backend.schemas import IterationOut, ReachAnswer, ReachIn, SessionOut
from personalizer import base, task, verdict
from storage import EndReason, FittingSession, Iteration, SessionState
from storage.types import utcnow


def resumed(session: Any, state: dict[str, Any]) -> base.Personalizer:
    """The personalizer of a session (a row), from its tuning name, settings, safe range and
    the stored `state`."""
    algorithm, _ = personalizer.TUNINGS[session.personalizer_kind]
    safe = base.range_settings(algorithm.settings_type, task.SafeRange.of(session))
    settings = session.personalizer_settings | safe
    return algorithm.from_state({"kind": algorithm.kind, "settings": settings, **state})


def personalizer_of(session: FittingSession) -> base.Personalizer:
    return resumed(session, session.personalizer_state)


def encode(value: Any) -> str:
    """JSON text as storage keeps it (no NaN: it is not JSON)."""
    return json.dumps(value, allow_nan=False, separators=(",", ":"))


class WarmPersonalizers:
    """Each session's personalizer kept in memory between its reaches, with the stored
    state text it was built from or wrote.

    The stored state stays the truth: an entry is used only while the session row still
    holds exactly that text, so a reach recorded by another process, a restart or any other
    change of the state is simply a miss, and the personalizer is rebuilt from the row.
    Taken out for the length of a reach (an update that is then refused is never kept).
    """

    def __init__(self, limit: int = 4096) -> None:
        self._entries: OrderedDict[int, tuple[str, base.Personalizer]] = OrderedDict()
        self._limit = limit
        self._lock = threading.Lock()

    def take(self, session: Row[Any]) -> base.Personalizer:
        with self._lock:
            entry = self._entries.pop(session.id, None)
        if entry is not None and entry[0] == session.personalizer_state:
            return entry[1]
        return resumed(session, json.loads(session.personalizer_state))

    def keep(self, session_id: int, state: str, p: base.Personalizer) -> None:
        with self._lock:
            self._entries[session_id] = (state, p)
            if len(self._entries) > self._limit:
                self._entries.popitem(last=False)


@dataclasses.dataclass(frozen=True)
class Recorded:
    """What one reach came to: the device's answer, and the committed events to publish."""

    answer: ReachAnswer
    events: tuple[Event, ...] = ()
    """Empty for a repeat of a stored reach: nothing new happened."""
    changed: FittingSession | None = None
    """The session, when the reach ended or paused it (committed; not yet announced)."""


def answer(session: Any) -> ReachAnswer:
    return ReachAnswer(
        iteration=session.next_iteration,
        theta=task.SafeRange.of(session).clamp(session.theta),
        state=session.state,
    )


def stored_answer(db: Session, session: Any, index: int) -> ReachAnswer:
    """The answer that acknowledged reach `index` when it was recorded."""
    following = storage.get_iteration(db, session.id, index + 1)
    theta = following.theta if following is not None else session.theta
    theta = task.SafeRange.of(session).clamp(theta)
    return ReachAnswer(iteration=index + 1, theta=theta, state=session.state)


def next_theta(
    p: base.Personalizer, applied: float, held: float | None, safe: task.SafeRange
) -> float:
    """θ for the reach after one made at `applied`: the personalizer's, or the one a clinician
    holds, reached at the session's step at most, inside its range (`safe`).

    A personalizer that limits its own step is given the session's, so on its own road its θ
    is taken as it is; while a clinician holds θ, and after a release until the
    personalizer's θ is reached again, θ moves towards the held θ, then back.
    """
    return safe.step_towards(applied, held if held is not None else p.theta)


def apply_reach(
    db: Session,
    session: Row[Any],
    reach: ReachIn,
    task_state: dict[str, Any] | None = None,
    *,
    gate: WriteGate,
    warm: WarmPersonalizers,
    device_connected: bool = False,
) -> Recorded:
    """Record one reach of `session` (its row, `storage.read_session`) and answer with the
    next; a repeat of a stored reach is answered as it was, and writes nothing.

    `task_state` is the simulated task's state after the reach (None for a device); `gate`
    commits it (on SQLite together with other sessions' reaches). Raises `storage.WrongState`
    unless running, `storage.IterationOutOfOrder` for a future index.
    """
    if reach.iteration < session.next_iteration:
        return Recorded(stored_answer(db, session, reach.iteration))
    p = warm.take(session)
    safe = task.SafeRange.of(session)
    applied = safe.clamp(session.theta)
    row: dict[str, Any] = {
        "session_id": session.id,
        "index": reach.iteration,
        "theta": applied,
        "theta_hat": session.theta_hat,
        "score": None,
        "end_error_cm": reach.end_error_cm,
        "reach_time_s": reach.reach_time_s,
        "discarded": reach.is_discarded,
        "held": session.held_theta is not None,
        "filtered_score": None,
        "gradient": None,
        "curvature": None,
        "uncertainty": None,
        "mode": None,
        "trajectory": reach.trajectory.model_dump(exclude_none=True) if reach.trajectory else None,
        "lsl_clock": reach.lsl_clock.model_dump() if reach.lsl_clock else None,
        "received_at": utcnow(),
    }
    if row["discarded"]:  # repeated at the same θ; the personalizer does not see it
        following = applied
    else:
        row["score"] = (
            reach.score
            if reach.score is not None
            else task.score(reach.end_error_cm, reach.reach_time_s)
        )
        own = p.theta
        p.update(row["score"], theta=None if math.isclose(applied, own, abs_tol=1e-12) else applied)
        last = p.last
        row |= {
            "theta_hat": last.theta_hat,
            "filtered_score": last.filtered_score,
            "gradient": last.gradient,
            "curvature": last.curvature,
            "mode": last.mode,
            "uncertainty": last.uncertainty,
        }
        following = next_theta(p, applied, session.held_theta, safe)
    state = encode(p.changing_state)
    after = SimpleNamespace(
        **{
            **session._mapping,
            "next_iteration": reach.iteration + 1,
            "theta": following,
            "theta_hat": row["theta_hat"],
        }
    )
    recorded = events.iteration_event(
        IterationOut.from_row(SimpleNamespace(**row)),
        SessionOut.from_row(after, accepted_theta=None, device_connected=device_connected),
    )
    recording = storage.Recording(
        row,
        next_theta=following,
        personalizer_state=state,
        task_state=None if task_state is None else encode(task_state),
        announce=events.announcement(recorded),
    )
    try:
        gate.record(db, recording)
    except storage.DuplicateIteration:  # another writer got there first: answer as it did
        again = storage.read_session(db, session.id)
        return Recorded(stored_answer(db, again, reach.iteration))
    warm.keep(session.id, state, p)
    changed = after_reach(db, after, p, row, gate.writer)
    return Recorded(answer(changed or after), (recorded,), changed)


def after_reach(
    db: Session,
    session: Any,
    p: base.Personalizer,
    row: dict[str, Any],
    writer: AbstractContextManager[object],
) -> FittingSession | None:
    """End or pause the session if the reach just recorded calls for it; the changed
    session (committed), or None."""
    scored = p.iteration - 1
    if row["discarded"]:
        failed = row["index"] - scored
        if failed >= session.planned_iterations:
            return end_after_reach(db, session, EndReason.too_many_failed_reaches, writer)
        if failed_in_a_row(db, session.id, row["index"]) >= lifecycle.FAILED_IN_A_ROW:
            return lifecycle.pause_for_failures(db, session, writer)
    elif scored >= session.planned_iterations:
        return end_after_reach(db, session, EndReason.planned, writer)
    elif session.stop_when_confident and may_be_confident(p):
        rows = results.scored_rows(db, session.id)
        probe = results.probe_amplitude(session)
        bounds = {"theta_min": session.theta_min, "theta_max": session.theta_max}
        if verdict.stop_now(*rows, probe_amplitude=probe, **bounds):
            return end_after_reach(db, session, EndReason.confident, writer)
    return None


def end_after_reach(
    db: Session, session: Any, reason: EndReason, writer: AbstractContextManager[object]
) -> FittingSession | None:
    try:
        return lifecycle.end(db, session, reason, writer=writer)
    except storage.WrongState:  # stopped meanwhile, or ended by another writer
        db.rollback()
        return None


def may_be_confident(p: base.Personalizer) -> bool:
    """A cheap look before reading the session's rows: enough reaches and a narrow interval."""
    sd = p.last.uncertainty if p.last else None
    return (
        p.iteration - 1 >= verdict.WINDOW + verdict.CONFIRM - 1
        and sd is not None
        and verdict.Z_95 * sd <= verdict.CONFIDENT_HALF_WIDTH
    )


def failed_in_a_row(db: Session, session_id: int, index: int) -> int:
    """Failed reaches in a row ending at `index` (looking back at most `FAILED_IN_A_ROW`)."""
    recent = db.scalars(
        select(Iteration.discarded)
        .where(Iteration.session_id == session_id, Iteration.index <= index)
        .order_by(Iteration.index.desc())
        .limit(lifecycle.FAILED_IN_A_ROW)
    ).all()
    return next((k for k, failed in enumerate(recent) if not failed), len(recent))


def unfinished_after_restart(
    db: Session, writer: AbstractContextManager[object]
) -> list[FittingSession]:
    """Sessions that were running when the process died, finishing those whose last reach
    was stored but whose finish was not."""
    running = []
    for session in storage.list_sessions(db, states=(SessionState.running,)):
        if personalizer_of(session).iteration - 1 >= session.planned_iterations:
            end_after_reach(db, session, EndReason.planned, writer)
        else:
            running.append(session)
    return running
