"""Fitting-session use cases: create a session, apply one reach, finish.

A reach takes one straight road, whatever its source: the session row → the personalizer
rebuilt from its stored state → one `update` → one commit of the iteration row together with
the session's new state (`storage.record_iteration`) → the answer (next iteration, next θ).
The stored state is the truth: nothing about a session lives only in memory, so a crash loses
no acknowledged iteration and any process can take the next reach.

Exactly once: a reach for an index already stored is answered again from storage and writes
nothing; one ahead of the next expected index is refused (`IterationOutOfOrder`).
"""

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

import personalizer
import storage
from backend import tasks
from backend.schemas import ReachAnswer, ReachIn, SessionIn
from personalizer import convergence, task
from storage import FittingSession, Iteration, Patient, SessionState, TaskKind


class InvalidSettings(ValueError):
    """The personalizer name or settings of a new session are not usable."""


def create_session(
    db: Session, patient: Patient, clinician_id: int, body: SessionIn
) -> FittingSession:
    """A new session in state `created`, with its personalizer and task at their start."""
    start = body.start_theta
    if start is None:
        start = storage.latest_personalized_theta(db, patient.id) or task.THETA_0
    try:
        p = personalizer.create(
            body.personalizer, **(body.personalizer_settings or {}), theta_0=task.clamp_theta(start)
        )
    except (TypeError, ValueError) as error:
        raise InvalidSettings(f"personalizer settings: {error}") from None
    simulated = body.task in (TaskKind.simulated, TaskKind.kinematic)
    seed = (body.seed if body.seed is not None else tasks.new_seed()) if simulated else None
    subject = None
    if body.task == TaskKind.simulated:
        subject = tasks.subject_parameters(body.subject)
    elif body.task == TaskKind.kinematic:
        subject = {"arm": dataclasses.asdict(tasks.patient_arm(patient))}
    return storage.create_session(
        db,
        patient.id,
        clinician_id,
        task_kind=body.task,
        personalizer_kind=body.personalizer or personalizer.registry.DEFAULT,
        personalizer_settings=dataclasses.asdict(p.settings),
        personalizer_state=p.state,
        theta=p.theta,
        theta_hat=p.theta_hat,
        planned_iterations=body.iterations,
        start_theta=p.settings.theta_0,
        seed=seed,
        subject=subject,
        speed=body.speed if simulated else None,
        task_state=tasks.initial_task_state(body.task, subject, seed),
    )


def answer(session: FittingSession) -> ReachAnswer:
    return ReachAnswer(
        iteration=session.next_iteration,
        theta=task.clamp_theta(session.theta),
        state=session.state,
    )


def stored_answer(db: Session, session: FittingSession, index: int) -> ReachAnswer:
    """The answer that acknowledged reach `index` when it was recorded."""
    following = storage.get_iteration(db, session.id, index + 1)
    theta = following.theta if following is not None else session.theta
    return ReachAnswer(iteration=index + 1, theta=task.clamp_theta(theta), state=session.state)


def apply_reach(
    db: Session, session_id: int, reach: ReachIn, task_state: dict[str, Any] | None = None
) -> tuple[ReachAnswer, Iteration | None]:
    """Record one reach and answer with the next; (answer, None) for a repeat of a stored one.

    `task_state` is the simulated task's state after the reach (None for a device). Raises
    `storage.WrongState` unless running, `storage.IterationOutOfOrder` for a future index.
    """
    session = storage.get_session(db, session_id)
    if reach.iteration < session.next_iteration:
        return stored_answer(db, session, reach.iteration), None
    p = personalizer.from_state(session.personalizer_state)
    theta = task.clamp_theta(session.theta)
    row = Iteration(
        session_id=session.id,
        index=reach.iteration,
        theta=theta,
        end_error_cm=reach.end_error_cm,
        reach_time_s=reach.reach_time_s,
        discarded=reach.is_discarded,
        task_state=task_state,
        trajectory=reach.trajectory.model_dump(exclude_none=True) if reach.trajectory else None,
    )
    if row.discarded:  # repeated at the same θ; the personalizer does not see it
        row.theta_hat = session.theta_hat
    else:
        row.score = (
            reach.score
            if reach.score is not None
            else task.score(reach.end_error_cm, reach.reach_time_s)
        )
        p.update(row.score)
        last = p.last
        row.theta_hat, row.filtered_score, row.gradient = (
            last.theta_hat,
            last.filtered_score,
            last.gradient,
        )
        row.curvature, row.mode, row.uncertainty = last.curvature, last.mode, last.uncertainty
    row.personalizer_state = p.state
    try:
        storage.record_iteration(db, row, next_theta=task.clamp_theta(p.theta))
    except storage.DuplicateIteration:  # another writer got there first: answer as it did
        db.refresh(session)
        return stored_answer(db, session, reach.iteration), None
    db.refresh(session)
    if p.iteration - 1 >= session.planned_iterations:  # the personalizer counts scored reaches
        finish(db, session)
    return answer(session), row


def scored_reaches(session: FittingSession) -> int:
    """Reaches the personalizer has seen (its own step counter: discarded ones excluded)."""
    return personalizer.from_state(session.personalizer_state).iteration - 1


def evidence(session: FittingSession, scored: Sequence[Iteration]) -> dict[str, Any]:
    """What a personalized θ rests on, from the session's scored (not discarded) rows in
    order: stored with the synergy at the finish, and what a report states for any session."""
    theta_hats = [r.theta_hat for r in scored]
    scores = [r.score for r in scored]
    return {
        "rule": convergence.RULE,
        "spread": convergence.spread(theta_hats),
        "converged": convergence.converged(theta_hats),
        "scored_reaches": len(scored),
        "discarded_reaches": session.next_iteration - 1 - len(scored),
        "mean_score_first_10": float(np.mean(scores[:10])) if scores else None,
        "mean_score_last_10": float(np.mean(scores[-10:])) if scores else None,
    }


def finish(db: Session, session: FittingSession) -> None:
    """Finish a session whose planned reaches are done, and store its personalized θ."""
    rows = db.scalars(
        select(Iteration)
        .where(Iteration.session_id == session.id, Iteration.discarded.is_(False))
        .order_by(Iteration.index)
    ).all()
    found = evidence(session, rows)
    try:
        storage.finish_session(
            db,
            session.id,
            personalized_theta=task.clamp_theta(session.theta_hat),
            converged=found["converged"],
            evidence=found,
        )
    except storage.WrongState:  # stopped meanwhile, or finished by another writer
        db.rollback()
        return
    storage.audit(
        db,
        "finish",
        None,
        patient_id=session.patient_id,
        session_id=session.id,
        detail={"personalized_theta": session.theta_hat},
    )
    db.commit()
    db.refresh(session)


def unfinished_after_restart(db: Session) -> list[FittingSession]:
    """Sessions that were running when the process died, finishing those whose last reach
    was stored but whose finish was not."""
    running = []
    for session in storage.list_sessions(db, states=(SessionState.running,)):
        if scored_reaches(session) >= session.planned_iterations:
            finish(db, session)
        else:
            running.append(session)
    return running
