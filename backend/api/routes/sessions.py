"""A fitting session: its state, iterations, lifecycle, hold, result, notes and device token.

Every route loads the session through `FittingSessionDep`: a session whose patient is of
another clinic is a 404, like one that does not exist.
"""

from collections.abc import Callable

from fastapi import APIRouter, Request, status
from sqlalchemy.orm import Session

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, LiveDep, SimulationsDep
from backend.api.responses import LIFECYCLE, RECORD, SIGNED_IN
from backend.live import fitting, revocation
from backend.live.reach import Live
from backend.schemas import (
    AcceptIn,
    DeviceToken,
    HoldIn,
    IterationOut,
    NoteIn,
    NoteOut,
    SessionOut,
)
from storage import EndReason, FittingSession, SessionNote, SessionState, TaskKind

router = APIRouter(prefix="/api/sessions", tags=["sessions"], responses=SIGNED_IN | RECORD)


@router.get("/{session_id}")
def get_session(session: FittingSessionDep, db: DbDep, live: LiveDep) -> SessionOut:
    return live.session_out(db, session)


@router.get("/{session_id}/iterations")
def list_iterations(session: FittingSessionDep, db: DbDep) -> list[IterationOut]:
    return [IterationOut.from_row(row) for row in storage.list_iterations(db, session.id)]


def _lifecycle(action: str, change: Callable[[Session, int], FittingSession], doc: str) -> None:
    def route(
        session: FittingSessionDep,
        clinician: ClinicianDep,
        db: DbDep,
        live: LiveDep,
        simulations: SimulationsDep,
    ) -> SessionOut:
        session = change(db, session.id)
        storage.audit(
            db, action, clinician.id, patient_id=session.patient_id, session_id=session.id
        )
        db.commit()
        live.changed(db, session)
        if session.task_kind != TaskKind.connected and session.state == SessionState.running:
            simulations.wake(session.id)
        return live.session_out(db, session)

    route.__name__ = f"{action}_session"
    route.__doc__ = doc
    router.add_api_route(f"/{{session_id}}/{action}", route, methods=["POST"], responses=LIFECYCLE)


_lifecycle(
    "start",
    storage.start_session,
    "Start the session (409 with its state if it cannot, or with `other_session_id` while "
    "another session of the patient is running or paused).",
)
_lifecycle("pause", storage.pause_session, "Pause the session (409 with its state if it cannot).")
_lifecycle("resume", storage.resume_session, "Resume the session (409 with its state if not).")


@router.post("/{session_id}/stop", responses=LIFECYCLE)
def stop_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Stop the session before its plan; its result (from the reaches so far) is kept on it,
    and cannot be accepted (409 with its state if it already ended)."""
    session = fitting.end(db, session, EndReason.stopped, clinician.id)
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/accept", responses=LIFECYCLE)
def accept_result(
    session: FittingSessionDep, body: AcceptIn, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Make the finished session's result (or `theta`, inside the range of θ the session
    applied) the patient's personalized θ. 409 unless finished and undecided; 422 for a θ
    outside the applied range."""
    fitting.accept(db, session, clinician.id, body)
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/reject", responses=LIFECYCLE)
def reject_result(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Keep the finished session's result on the session only: it never becomes the patient's
    θ. 409 unless finished and undecided."""
    session = storage.reject_result(db, session.id, clinician.id)
    storage.audit(db, "reject", clinician.id, patient_id=session.patient_id, session_id=session.id)
    db.commit()
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/hold", responses=LIFECYCLE)
def hold_theta(
    session: FittingSessionDep, body: HoldIn, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Hold θ at `theta` (absent: the θ about to be applied) while running or paused; θ
    moves there at ≤ 0.1 a reach, and the personalizer still learns from every held reach."""
    theta = body.theta if body.theta is not None else session.theta
    return _change_hold(db, live, session.id, clinician.id, theta)


@router.post("/{session_id}/release", responses=LIFECYCLE)
def release_theta(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Return θ to the personalizer (at ≤ 0.1 a reach) while running or paused."""
    return _change_hold(db, live, session.id, clinician.id, None)


def _change_hold(
    db: Session, live: Live, session_id: int, clinician_id: int, theta: float | None
) -> SessionOut:
    session = storage.hold_theta(db, session_id, theta)
    storage.audit(
        db,
        "hold" if theta is not None else "release",
        clinician_id,
        patient_id=session.patient_id,
        session_id=session.id,
        detail={"theta": theta},
    )
    db.commit()
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/archive", responses=LIFECYCLE)
def archive_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Take the session out of the patient's usual list, keeping every record (409 while it
    is running or paused: stop it first; or when already archived)."""
    return _archive(db, live, storage.archive_session, "archive-session", session, clinician.id)


@router.post("/{session_id}/restore", responses=LIFECYCLE)
def restore_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Bring an archived session back to the patient's usual list (409 when not archived)."""
    return _archive(db, live, storage.restore_session, "restore-session", session, clinician.id)


def _archive(
    db: Session,
    live: Live,
    change: Callable[[Session, int], FittingSession],
    action: str,
    session: FittingSession,
    clinician_id: int,
) -> SessionOut:
    session = change(db, session.id)
    storage.audit(db, action, clinician_id, patient_id=session.patient_id, session_id=session.id)
    db.commit()
    live.changed(db, session)
    return live.session_out(db, session)


def note_out(db: Session, note: SessionNote) -> NoteOut:
    author = storage.get_clinician(db, note.clinician_id).display_name
    return NoteOut.model_validate(
        {c: getattr(note, c) for c in NoteOut.model_fields if c != "author"} | {"author": author}
    )


@router.post("/{session_id}/notes", status_code=status.HTTP_201_CREATED)
def add_note(
    session: FittingSessionDep, body: NoteIn, clinician: ClinicianDep, db: DbDep
) -> NoteOut:
    """A timestamped note on the session, signed by the clinician."""
    note = storage.add_note(db, session.id, clinician.id, body.text)
    storage.audit(
        db,
        "note",
        clinician.id,
        patient_id=session.patient_id,
        session_id=session.id,
        detail={"note_id": note.id},
    )
    db.commit()
    return note_out(db, note)


@router.get("/{session_id}/notes")
def list_notes(session: FittingSessionDep, db: DbDep) -> list[NoteOut]:
    """The session's notes, oldest first."""
    return [note_out(db, note) for note in storage.list_notes(db, session.id)]


@router.post("/{session_id}/device-token", status_code=status.HTTP_201_CREATED)
def issue_device_token(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, request: Request
) -> DeviceToken:
    """A token for this session's task endpoints only, replacing any earlier one (whose open
    task socket is closed at once); shown once."""
    token = storage.issue_device_token(db, session.id)
    storage.audit(
        db, "device-token", clinician.id, patient_id=session.patient_id, session_id=session.id
    )
    db.commit()
    request.app.state.revocations.revoke(revocation.device(session.id))
    return DeviceToken(token=token, task_url=f"/api/sessions/{session.id}/task")
