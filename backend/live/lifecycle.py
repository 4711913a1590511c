"""Every transition of a fitting session, each in one place.

A clinician's transition takes one road: the change in `storage` (which refuses a wrong
state) → the audit entry → one commit → the committed change told to the session's
watchers in every process (`Live.changed`) → the API's view of the session. A route is one
call to a `Lifecycle` method; a simulated session that is now running is woken to be driven.

    created ─start→ running ─pause→ paused ─resume→ running
    running, paused ─stop→ stopped            running ─(its last reach)→ finished
    running, paused: hold θ / release it      finished ─accept | reject→ decided
    accepted ─revoke→ accepted, then revoked (the patient's θ: the one accepted before)
    accepted ─configure→ sent to the patient's prosthesis ─(the device acknowledges)→ on it
    any ended session ─archive→ archived ─restore→ back in the usual list

A decision on a result is signed: the route has checked the clinician's password first.

A reach's own transitions: a session finished as planned, or stopped for too many failed
reaches, by `ending_with`, stored in the reach's own transaction (the live path tells the end
with the reach's event); finished as confident (`end_after_reach`) or paused for failed
reaches (`pause_for_failures`) after the reach's commit, in the writer's turn. A simulated
session whose reaches storage cannot take is paused (`pause_for_storage`) and resumed once
storage answers (`resume_after_storage`) by its driver. After a restart,
`unfinished_after_restart` finishes the sessions whose last reach was stored but whose
finish was not.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
from contextlib import AbstractContextManager
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session

import personalizer
import storage
from backend.contracts import AuditAction
from backend.live import task_sources
from backend.live.errors import InvalidDecision, InvalidRange, InvalidSettings, NeedsOverride
from backend.live.results import result_of, session_result
from backend.live.warm import resumed
from backend.schemas import (
    AcceptIn,
    ConfiguredIn,
    ProsthesisConfigurationOut,
    RejectIn,
    RevokeIn,
    SessionIn,
    SessionOut,
)
from personalizer import base, task
from storage import (
    EndReason,
    FittingSession,
    LiveSession,
    Patient,
    PauseReason,
    SessionState,
    Signed,
    TaskKind,
)
from storage.types import utcnow

if TYPE_CHECKING:
    from backend.live.reach import Live
    from backend.live.simulations import Simulations

NO_TURN = contextlib.nullcontext()
"""No writer's turn: for a change that takes none (a clinician's stop; tests)."""

FAILED_IN_A_ROW = 10
"""Failed reaches in a row after which the session pauses for the clinician to check the task."""
PRIOR_SD_FLOOR = 0.05
"""θ units: the least uncertainty a warm start assumes of an accepted θ (people change between
sessions, so an accepted θ is never taken as exact)."""
PRIOR_SD_UNKNOWN = 0.15
"""θ units: the prior's sd when the accepted result had no interval."""


class Lifecycle:
    """The clinician's transitions, each committed, announced and answered with the session."""

    def __init__(self, live: Live, simulations: Simulations) -> None:
        self._live = live
        self._simulations = simulations

    def create(
        self, db: Session, patient: Patient, clinician_id: int, body: SessionIn
    ) -> SessionOut:
        """A new session in state `created` (see `new_session`)."""
        session, p = created_session(db, patient, clinician_id, body)
        storage.audit(
            db,
            AuditAction.create_session,
            clinician_id,
            patient_id=patient.id,
            session_id=session.id,
        )
        db.commit()
        self._live.warm.created(session, p)
        return self._live.session_out(db, session)

    def start(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._running(
            db, storage.start_session(db, session.id), AuditAction.start, clinician_id
        )

    def pause(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._told(
            db, storage.pause_session(db, session.id), AuditAction.pause, clinician_id
        )

    def resume(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._running(
            db, storage.resume_session(db, session.id), AuditAction.resume, clinician_id
        )

    def stop(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        """Stop before the plan, keeping the result of the reaches so far (audited by `end`)."""
        session = end(db, session, EndReason.stopped, clinician_id)
        return self._announced(db, session)

    def hold(
        self, db: Session, session: FittingSession, clinician_id: int, theta: float | None
    ) -> SessionOut:
        """Hold θ at `theta` (None: the θ about to be applied), inside the session's range."""
        theta = session.theta if theta is None else theta
        check_inside(task.SafeRange.of(session), theta, "the held θ")
        return self._told(
            db,
            storage.hold_theta(db, session.id, theta),
            AuditAction.hold,
            clinician_id,
            detail={"theta": theta},
        )

    def release(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._told(
            db,
            storage.hold_theta(db, session.id, None),
            AuditAction.release,
            clinician_id,
            detail={"theta": None},
        )

    def accept(
        self, db: Session, session: FittingSession, clinician_id: int, body: AcceptIn
    ) -> SessionOut:
        """The result (or `body.theta`) made the patient's θ (audited by `accept`)."""
        accept(db, session, clinician_id, body)
        return self._announced(db, session)

    def reject(
        self, db: Session, session: FittingSession, clinician_id: int, body: RejectIn
    ) -> SessionOut:
        """The result kept on the session only, with the clinician's reason."""
        session = storage.reject_result(db, session.id, clinician_id, body.reason)
        return self._told(db, session, AuditAction.reject, clinician_id)

    def revoke(
        self, db: Session, session: FittingSession, clinician_id: int, body: RevokeIn
    ) -> SessionOut:
        """Undo the acceptance of the result, with the clinician's reason: the patient's θ is
        again the one accepted before it (or none)."""
        revoked = storage.revoke_acceptance(db, session.id, clinician_id, body.reason)
        now = storage.accepted_synergy(db, session.patient_id)
        detail = {"theta": revoked.theta, "patient_theta": now and now.theta}
        return self._told(db, session, AuditAction.revoke, clinician_id, detail=detail)

    def configure(
        self, db: Session, session: FittingSession, clinician_id: int
    ) -> ProsthesisConfigurationOut:
        """Send the session's accepted θ to the patient's prosthesis (by its serial); the
        device picks it up and acknowledges it (`configured`). 409 `not-accepted` unless the
        acceptance stands, `superseded` when a later acceptance replaced it as the patient's
        θ, `no-prosthesis` without a serial on the patient's record."""
        theta = storage.accepted_theta_of(db, session)
        signatures = storage.signatures_of(db, session.id)
        signature = next((s for s in signatures if s.action == Signed.accept), None)
        if theta is None or signature is None:
            revoked = any(s.action == Signed.revoke for s in signatures)
            raise storage.NotAccepted(session.id, revoked=revoked)
        if by := storage.superseded_by(db, session):
            raise storage.Superseded(session.id, by)
        patient = storage.get_patient(db, session.patient_id)
        if not patient.prosthesis_serial:
            raise storage.NoProsthesis(patient.id)
        configuration = storage.request_configuration(
            db,
            patient_id=patient.id,
            session_id=session.id,
            signature_id=signature.id,
            serial=patient.prosthesis_serial,
            theta=theta,
            clinician_id=clinician_id,
        )
        storage.audit(
            db,
            AuditAction.configure,
            clinician_id,
            patient_id=patient.id,
            session_id=session.id,
            detail={"theta": theta, "serial": patient.prosthesis_serial},
        )
        db.commit()
        return ProsthesisConfigurationOut.from_row(configuration)

    def configured(
        self, db: Session, session_id: int, body: ConfiguredIn
    ) -> ProsthesisConfigurationOut:
        """The device's acknowledgement: its prosthesis holds the configuration's θ from now."""
        configuration = storage.acknowledge_configuration(
            db, body.configuration, session_id, body.serial
        )
        storage.audit(
            db,
            AuditAction.configured,
            None,
            patient_id=configuration.patient_id,
            session_id=session_id,
            detail={"theta": configuration.theta, "serial": configuration.serial},
        )
        db.commit()
        return ProsthesisConfigurationOut.from_row(configuration)

    def archive(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._told(
            db, storage.archive_session(db, session.id), AuditAction.archive_session, clinician_id
        )

    def restore(self, db: Session, session: FittingSession, clinician_id: int) -> SessionOut:
        return self._told(
            db, storage.restore_session(db, session.id), AuditAction.restore_session, clinician_id
        )

    def _running(
        self, db: Session, session: FittingSession, action: AuditAction, clinician_id: int
    ) -> SessionOut:
        out = self._told(db, session, action, clinician_id)
        if session.task_kind != TaskKind.connected and session.state == SessionState.running:
            self._simulations.wake(session.id)
        return out

    def _told(
        self,
        db: Session,
        session: FittingSession,
        action: AuditAction,
        clinician_id: int,
        detail: dict[str, float | None] | None = None,
    ) -> SessionOut:
        """Audit the change just made to `session`, commit, announce, answer."""
        storage.audit(
            db,
            action,
            clinician_id,
            patient_id=session.patient_id,
            session_id=session.id,
            detail=detail,
        )
        db.commit()
        return self._announced(db, session)

    def _announced(self, db: Session, session: FittingSession) -> SessionOut:
        self._live.changed(db, session)
        return self._live.session_out(db, session)


def warm_start(db: Session, patient_id: int) -> tuple[int, base.Prior] | None:
    """The patient's accepted θ as a prior, with the session it came from; None without one."""
    synergy = storage.accepted_synergy(db, patient_id)
    if synergy is None:
        return None
    result = storage.get_session(db, synergy.session_id).result or {}
    sd = result.get("sd")
    sd = PRIOR_SD_UNKNOWN if sd is None else max(sd, PRIOR_SD_FLOOR)
    return synergy.session_id, base.Prior(theta=synergy.theta, sd=sd)


def check_inside(safe: task.SafeRange, theta: float, what: str) -> None:
    if not safe.theta_min <= theta <= safe.theta_max:
        raise InvalidRange(
            f"{what} {theta} lies outside the session's range {safe.theta_min}-{safe.theta_max}"
        )


def safe_range_of(body: SessionIn) -> task.SafeRange:
    try:
        return task.SafeRange(body.theta_min, body.theta_max, body.max_step)
    except ValueError as error:
        raise InvalidRange(str(error)) from None


def stored_settings(p: base.Personalizer) -> dict[str, Any]:
    """The personalizer's settings as a session stores them: without its range, which the
    session's own columns hold."""
    settings = dataclasses.asdict(p.settings)
    return {k: v for k, v in settings.items() if k not in base.RANGE_FIELDS}


def new_session(
    db: Session, patient: Patient, clinician_id: int, body: SessionIn
) -> FittingSession:
    """A new session in state `created`, with its personalizer and task at their start: at the
    patient's accepted θ with it as the prior (both taken into the session's range), unless
    told where to start."""
    return created_session(db, patient, clinician_id, body)[0]


def created_session(
    db: Session, patient: Patient, clinician_id: int, body: SessionIn
) -> tuple[FittingSession, base.Personalizer]:
    """`new_session`, and the personalizer it was created with."""
    safe = safe_range_of(body)
    if body.start_theta is not None:
        check_inside(safe, body.start_theta, "start_theta")
    known = warm_start(db, patient.id)
    prior_session_id, prior = known if known else (None, None)
    if prior is not None:
        prior = dataclasses.replace(prior, theta=safe.clamp(prior.theta))
    start = body.start_theta
    if start is None:
        start = prior.theta if prior else task.THETA_0
    try:
        p = personalizer.create(
            body.personalizer,
            prior=prior,
            safe_range=safe,
            **(body.personalizer_settings or {}),
            theta_0=safe.clamp(start),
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
    session = storage.create_session(
        db,
        patient.id,
        clinician_id,
        task_kind=body.task,
        tuning=body.personalizer or personalizer.registry.DEFAULT,
        personalizer_settings=stored_settings(p),
        personalizer_state=p.changing_state,
        theta=p.theta,
        theta_hat=p.theta_hat,
        planned_iterations=body.iterations,
        safe_range=(safe.theta_min, safe.theta_max, safe.max_step),
        start_theta=p.settings.theta_0,
        seed=seed,
        subject=subject,
        speed=body.speed if simulated else None,
        task_state=task_sources.initial_task_state(body.task, subject, seed),
        stop_when_confident=body.stop_when_confident,
        prior_session_id=prior_session_id,
    )
    return session, p


FINISHING = (EndReason.planned, EndReason.confident)
"""The reasons a session ends finished; it ends stopped for the others."""


def end(
    db: Session,
    session: LiveSession | FittingSession,
    reason: EndReason,
    clinician_id: int | None = None,
    *,
    writer: AbstractContextManager[object] = NO_TURN,
) -> FittingSession:
    """End the session with its result: finished (planned, confident) or stopped (by a
    clinician, too many failed reaches). Raises `storage.WrongState` if it already ended.
    The result's reads come before the writer's turn."""
    result = session_result(db, session)
    finishes = reason in FINISHING
    change = storage.finish_session if finishes else storage.stop_session
    with writer:
        ended = change(db, session.id, end_reason=reason, result=result)
        storage.audit(
            db,
            AuditAction.finish if finishes else AuditAction.stop,
            clinician_id,
            patient_id=session.patient_id,
            session_id=session.id,
            detail=_end_detail(reason, result),
        )
        db.commit()
    return ended


def _end_detail(reason: EndReason, result: dict[str, Any]) -> dict[str, Any]:
    return {"end_reason": str(reason), "theta": result["theta"], "verdict": result["verdict"]}


def ending_with(
    session: LiveSession, reason: EndReason, row: dict[str, Any], scored: list[list[Any]]
) -> tuple[LiveSession, storage.Ending]:
    """`end` of `session` after the reach `row`, to be stored with the reach in its own
    transaction (`storage.Recording.ending`), from `scored`, the reaches stored before it
    (`storage.scored_columns`): the same result, state and audit entry, no commit of its own.
    With it the session as it will be once stored (ended, its result on it)."""
    if not row["discarded"]:
        scored = [[*column, row[name]] for column, name in zip(scored, _SCORED, strict=True)]
    result = result_of(session, scored, session.next_iteration - 1)
    finishes = reason in FINISHING
    state = SessionState.finished if finishes else SessionState.stopped
    at = utcnow()
    ending = storage.Ending(
        state,
        reason,
        json.dumps(result, allow_nan=False),  # as the engine's serialiser writes it
        session.patient_id,
        AuditAction.finish if finishes else AuditAction.stop,
        json.dumps(_end_detail(reason, result), allow_nan=False),
        at,
    )
    ended = dataclasses.replace(
        session, state=state, end_reason=reason, result=result, held_theta=None, ended_at=at
    )
    return ended, ending


_SCORED = ("theta_hat", "uncertainty", "theta", "score")
"""The row's columns in `storage.scored_columns`' order."""


def end_after_reach(
    db: Session,
    session: LiveSession | FittingSession,
    reason: EndReason,
    writer: AbstractContextManager[object],
) -> FittingSession | None:
    """`end`, unless the session was stopped meanwhile or ended by another writer (None)."""
    try:
        return end(db, session, reason, writer=writer)
    except storage.WrongState:
        db.rollback()
        return None


def unfinished_after_restart(
    db: Session, writer: AbstractContextManager[object]
) -> list[FittingSession]:
    """Sessions that were running when the process died, finishing those whose last reach
    was stored but whose finish was not."""
    running = []
    for session in storage.list_sessions(db, states=(SessionState.running,)):
        p = resumed(session, session.personalizer_state)
        if p.iteration - 1 >= session.planned_iterations:
            end_after_reach(db, session, EndReason.planned, writer)
        else:
            running.append(session)
    return running


def pause_for_failures(
    db: Session, session: LiveSession, writer: AbstractContextManager[object]
) -> FittingSession | None:
    """Pause after `FAILED_IN_A_ROW` failed reaches, for the clinician to look; the paused
    session, or None when it was paused or stopped meanwhile."""
    return _service_change(db, session.id, PauseReason.failed_reaches, writer, pause=True)


def pause_for_storage(
    db: Session, session_id: int, writer: AbstractContextManager[object]
) -> FittingSession | None:
    """Pause a simulated session whose reaches storage could not take (`storage-unavailable`);
    None when it was paused or stopped meanwhile. Raises what storage raises while it still
    cannot answer."""
    return _service_change(db, session_id, PauseReason.storage_unavailable, writer, pause=True)


def resume_after_storage(
    db: Session, session_id: int, writer: AbstractContextManager[object]
) -> FittingSession | None:
    """Resume a session `pause_for_storage` paused, storage answering again; None when a
    clinician stopped it meanwhile."""
    return _service_change(db, session_id, PauseReason.storage_unavailable, writer, pause=False)


def _service_change(
    db: Session,
    session_id: int,
    reason: PauseReason,
    writer: AbstractContextManager[object],
    *,
    pause: bool,
) -> FittingSession | None:
    """The service's own pause (or resume of its pause for `reason`), audited with the reason
    and committed; None when the session is not in the state it changes."""
    with writer:
        try:
            changed = (
                storage.pause_session(db, session_id, reason)
                if pause
                else storage.resume_session(db, session_id, paused_for=reason)
            )
        except storage.WrongState:
            db.rollback()
            return None
        storage.audit(
            db,
            AuditAction.pause if pause else AuditAction.resume,
            None,
            patient_id=changed.patient_id,
            session_id=session_id,
            detail={"reason": reason},
        )
        db.commit()
    return changed


def accept(db: Session, session: FittingSession, clinician_id: int, body: AcceptIn) -> float:
    """Make the finished session's result (or a θ the clinician chose inside the range it
    applied) the patient's personalized θ; returns the θ accepted. A verdict other than
    converged needs the clinician's `override_reason` (`NeedsOverride`)."""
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
    override = result["verdict"] != "converged"
    if override and body.override_reason is None:
        raise NeedsOverride(
            f"the verdict is {result['verdict']}: accepting it needs an override_reason"
        )
    theta = result["theta"] if body.theta is None else body.theta
    storage.accept_result(
        db, session.id, clinician_id, theta, reason=body.override_reason, override=override
    )
    storage.audit(
        db,
        AuditAction.accept,
        clinician_id,
        patient_id=session.patient_id,
        session_id=session.id,
        detail={
            "theta": theta,
            "recommended": result["theta"],
            "verdict": result["verdict"],
            "override": override,
        },
    )
    db.commit()
    return theta
