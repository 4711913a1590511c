"""Fitting-session use cases: create a session, apply one reach, end it, decide on its result.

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
is computed from the few columns it needs of the scored reaches (`scored_rows`), read before
the writer's turn (`writer`: the SQLite writer's lock, see `backend.live.gate`).
"""

import contextlib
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
from backend.live import events, task_sources
from backend.live.fanout import Event
from backend.live.gate import WriteGate
from backend.schemas import AcceptIn, IterationOut, ReachAnswer, ReachIn, SessionIn, SessionOut
from personalizer import base, task, verdict
from storage import EndReason, FittingSession, Iteration, Patient, SessionState, TaskKind
from storage.types import utcnow

NO_TURN = contextlib.nullcontext()
"""The writer's turn where nobody takes turns (PostgreSQL; tests)."""

FAILED_IN_A_ROW = 10
"""Failed reaches in a row after which the session pauses for the clinician to check the task."""
PRIOR_SD_FLOOR = 0.05
"""θ units: the least uncertainty a warm start assumes of an accepted θ (people change between
sessions, so an accepted θ is never taken as exact)."""
PRIOR_SD_UNKNOWN = 0.15
"""θ units: the prior's sd when the accepted result had no interval."""


class InvalidSettings(ValueError):
    """The personalizer name or settings of a new session are not usable."""


class InvalidDecision(ValueError):
    """An accepted θ outside the range the session applied, or a result that cannot be accepted."""


def warm_start(db: Session, patient_id: int) -> tuple[int, base.Prior] | None:
    """The patient's accepted θ as a prior, with the session it came from; None without one."""
    synergy = storage.accepted_synergy(db, patient_id)
    if synergy is None:
        return None
    result = storage.get_session(db, synergy.session_id).result or {}
    sd = result.get("sd")
    sd = PRIOR_SD_UNKNOWN if sd is None else max(sd, PRIOR_SD_FLOOR)
    return synergy.session_id, base.Prior(theta=task.clamp_theta(synergy.theta), sd=sd)


def create_session(
    db: Session, patient: Patient, clinician_id: int, body: SessionIn
) -> FittingSession:
    """A new session in state `created`, with its personalizer and task at their start: at the
    patient's accepted θ with it as the prior, unless told where to start."""
    known = warm_start(db, patient.id)
    prior_session_id, prior = known if known else (None, None)
    start = body.start_theta
    if start is None:
        start = prior.theta if prior else task.THETA_0
    try:
        p = personalizer.create(
            body.personalizer,
            prior=prior,
            **(body.personalizer_settings or {}),
            theta_0=task.clamp_theta(start),
        )
    except (TypeError, ValueError, ArithmeticError) as error:  # ArithmeticError: overflow
        raise InvalidSettings(f"personalizer settings: {error}") from None
    simulated = body.task in (TaskKind.simulated, TaskKind.kinematic)
    seed = (body.seed if body.seed is not None else task_sources.new_seed()) if simulated else None
    subject = None
    if body.task == TaskKind.simulated:
        subject = task_sources.subject_parameters(body.subject)
    elif body.task == TaskKind.kinematic:
        subject = {"arm": dataclasses.asdict(task_sources.patient_arm(patient))}
    return storage.create_session(
        db,
        patient.id,
        clinician_id,
        task_kind=body.task,
        personalizer_kind=body.personalizer or personalizer.registry.DEFAULT,
        personalizer_settings=dataclasses.asdict(p.settings),
        personalizer_state=p.changing_state,
        theta=p.theta,
        theta_hat=p.theta_hat,
        planned_iterations=body.iterations,
        start_theta=p.settings.theta_0,
        seed=seed,
        subject=subject,
        speed=body.speed if simulated else None,
        task_state=task_sources.initial_task_state(body.task, subject, seed),
        stop_when_confident=body.stop_when_confident,
        prior_session_id=prior_session_id,
    )


def resumed(tuning: str, settings: dict[str, Any], state: dict[str, Any]) -> base.Personalizer:
    """The personalizer of a session, from its tuning name, settings and stored state."""
    algorithm, _ = personalizer.TUNINGS[tuning]
    return algorithm.from_state({"kind": algorithm.kind, "settings": settings, **state})


def personalizer_of(session: FittingSession) -> base.Personalizer:
    return resumed(
        session.personalizer_kind, session.personalizer_settings, session.personalizer_state
    )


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
        return resumed(
            session.personalizer_kind,
            session.personalizer_settings,
            json.loads(session.personalizer_state),
        )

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
        theta=task.clamp_theta(session.theta),
        state=session.state,
    )


def stored_answer(db: Session, session: Any, index: int) -> ReachAnswer:
    """The answer that acknowledged reach `index` when it was recorded."""
    following = storage.get_iteration(db, session.id, index + 1)
    theta = following.theta if following is not None else session.theta
    return ReachAnswer(iteration=index + 1, theta=task.clamp_theta(theta), state=session.state)


def next_theta(p: base.Personalizer, applied: float, own: float, held: float | None) -> float:
    """θ for the reach after one made at `applied`, when the personalizer had asked for `own`.

    On its own road the personalizer's θ is taken as it is. While a clinician holds θ, and
    after a release until the personalizer's θ is reached again, θ moves at most
    `MAX_STEP` a reach: towards the held θ, then back.
    """
    target = held if held is not None else p.theta
    if held is None and math.isclose(applied, own, abs_tol=1e-12):
        return task.clamp_theta(target)
    step = personalizer.bayes_quadratic.MAX_STEP
    return task.clamp_theta(min(max(target, applied - step), applied + step))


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
    applied = task.clamp_theta(session.theta)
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
        following = next_theta(p, applied, own, session.held_theta)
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
        if failed_in_a_row(db, session.id, row["index"]) >= FAILED_IN_A_ROW:
            return pause_for_failures(db, session, writer)
    elif scored >= session.planned_iterations:
        return end_after_reach(db, session, EndReason.planned, writer)
    elif session.stop_when_confident and may_be_confident(p):
        rows = scored_rows(db, session.id)
        if verdict.stop_now(*rows, probe_amplitude=probe_amplitude(session)):
            return end_after_reach(db, session, EndReason.confident, writer)
    return None


def end_after_reach(
    db: Session, session: Any, reason: EndReason, writer: AbstractContextManager[object]
) -> FittingSession | None:
    try:
        return end(db, session, reason, writer=writer)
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
        .limit(FAILED_IN_A_ROW)
    ).all()
    return next((k for k, failed in enumerate(recent) if not failed), len(recent))


def pause_for_failures(
    db: Session, session: Any, writer: AbstractContextManager[object]
) -> FittingSession | None:
    reason = (
        f"{FAILED_IN_A_ROW} failed reaches in a row: check the task and the patient, "
        "then resume or stop"
    )
    with writer:
        try:
            paused = storage.pause_session(db, session.id, reason)
        except storage.WrongState:  # paused or stopped meanwhile
            db.rollback()
            return None
        storage.audit(
            db,
            "pause",
            None,
            patient_id=session.patient_id,
            session_id=session.id,
            detail={"reason": "failed-reaches"},
        )
        db.commit()
    return paused


def probe_amplitude(session: Any) -> float:
    """How far the personalizer's own probe moves θ from θ̂ (0 without a probe), from the
    stored settings alone (a result must not need the personalizer rebuilt)."""
    return session.personalizer_settings.get("dither_amplitude", 0.0)


def scored_rows(db: Session, session_id: int) -> list[list[Any]]:
    """[θ̂, its sd, the applied θ, the score] over the scored reaches in order: what a verdict
    reads (only those columns, not the stored states and trajectories)."""
    rows = db.execute(
        select(Iteration.theta_hat, Iteration.uncertainty, Iteration.theta, Iteration.score)
        .where(Iteration.session_id == session_id, Iteration.discarded.is_(False))
        .order_by(Iteration.index)
    ).all()
    return [list(column) for column in zip(*rows, strict=True)] if rows else [[], [], [], []]


def session_result(db: Session, session: Any) -> dict[str, Any]:
    """The session's result from its scored reaches, with the counts it rests on."""
    theta_hats, sds, applied, scores = scored_rows(db, session.id)
    probe = probe_amplitude(session)
    found = verdict.assess(theta_hats, sds, applied, scores, probe_amplitude=probe)
    tried = found.applied_range
    return {
        **dataclasses.asdict(found),
        "acceptable": tried is not None
        and tried[0] - probe - verdict.EDGE_TOLERANCE <= found.theta <= tried[1] + probe,
        "rule": verdict.RULE,
        "scored_reaches": len(theta_hats),
        "repeated_reaches": session.next_iteration - 1 - len(theta_hats),
    }


def end(
    db: Session,
    session: Any,
    reason: EndReason,
    clinician_id: int | None = None,
    *,
    writer: AbstractContextManager[object] = NO_TURN,
) -> FittingSession:
    """End the session with its result: finished (planned, confident) or stopped (by a
    clinician, too many failed reaches). Raises `storage.WrongState` if it already ended.
    The result's reads come before the writer's turn."""
    result = session_result(db, session)
    with writer:
        if reason in (EndReason.planned, EndReason.confident):
            ended = storage.finish_session(db, session.id, end_reason=reason, result=result)
        else:
            ended = storage.stop_session(db, session.id, end_reason=reason, result=result)
        storage.audit(
            db,
            "finish" if ended.state == SessionState.finished else "stop",
            clinician_id,
            patient_id=session.patient_id,
            session_id=session.id,
            detail={
                "end_reason": str(reason),
                "theta": result["theta"],
                "verdict": result["verdict"],
            },
        )
        db.commit()
    return ended


def accept(db: Session, session: FittingSession, clinician_id: int, body: AcceptIn) -> float:
    """Make the finished session's result (or a θ the clinician chose inside the range it
    applied) the patient's personalized θ; returns the θ accepted."""
    result = session.result
    if session.state != SessionState.finished or result is None:
        raise storage.WrongState(session.id, session.state, "accept its result")
    if result.get("applied_range") is None:
        raise InvalidDecision("the session has no scored reach: there is no θ to accept")
    low, high = result["applied_range"]
    if body.theta is None and not result.get("acceptable", True):
        raise InvalidDecision(
            f"the recommendation {result['theta']:.3f} lies outside the synergies the session "
            f"applied ({low:.3f} to {high:.3f}): accept a θ inside that range"
        )
    if body.theta is not None and not low <= body.theta <= high:
        raise InvalidDecision(
            f"theta {body.theta:.3f} lies outside the synergies the session applied "
            f"({low:.3f} to {high:.3f}): accept a θ inside that range"
        )
    theta = result["theta"] if body.theta is None else body.theta
    storage.accept_result(db, session.id, clinician_id, theta)
    storage.audit(
        db,
        "accept",
        clinician_id,
        patient_id=session.patient_id,
        session_id=session.id,
        detail={"theta": theta, "recommended": result["theta"], "verdict": result["verdict"]},
    )
    db.commit()
    return theta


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
