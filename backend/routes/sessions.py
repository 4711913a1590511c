"""A fitting session: its state, iterations, lifecycle, hold, result, notes and device token."""

from collections.abc import Callable

from fastapi import APIRouter, status
from sqlalchemy.orm import Session

import storage
from backend import fitting
from backend.deps import ClinicianDep, DbDep, LiveDep, SimulationsDep
from backend.live import Live
from backend.schemas import AcceptIn, DeviceToken, HoldIn, IterationOut, NoteIn, NoteOut, SessionOut
from storage import EndReason, FittingSession, SessionNote, SessionState, TaskKind

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


@router.get("/{session_id}")
def get_session(session_id: int, clinician: ClinicianDep, db: DbDep, live: LiveDep) -> SessionOut:
    return live.session_out(db, storage.get_session(db, session_id))


@router.get("/{session_id}/iterations")
def list_iterations(session_id: int, clinician: ClinicianDep, db: DbDep) -> list[IterationOut]:
    storage.get_session(db, session_id)
    return [IterationOut.from_row(row) for row in storage.list_iterations(db, session_id)]


def _lifecycle(action: str, change: Callable[[Session, int], FittingSession], doc: str) -> None:
    def route(
        session_id: int,
        clinician: ClinicianDep,
        db: DbDep,
        live: LiveDep,
        simulations: SimulationsDep,
    ) -> SessionOut:
        session = change(db, session_id)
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
    router.add_api_route(f"/{{session_id}}/{action}", route, methods=["POST"])


_lifecycle(
    "start",
    storage.start_session,
    "Start the session (409 with its state if it cannot, or with `other_session_id` while "
    "another session of the patient is running or paused).",
)
_lifecycle("pause", storage.pause_session, "Pause the session (409 with its state if it cannot).")
_lifecycle("resume", storage.resume_session, "Resume the session (409 with its state if not).")


@router.post("/{session_id}/stop")
def stop_session(session_id: int, clinician: ClinicianDep, db: DbDep, live: LiveDep) -> SessionOut:
    """Stop the session before its plan; its result (from the reaches so far) is kept on it,
    and cannot be accepted (409 with its state if it already ended)."""
    session = storage.get_session(db, session_id)
    session = fitting.end(db, session, EndReason.stopped, clinician.id)
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/accept")
def accept_result(
    session_id: int, body: AcceptIn, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Make the finished session's result (or `theta`, inside the range of θ the session
    applied) the patient's personalized θ. 409 unless finished and undecided; 422 for a θ
    outside the applied range."""
    session = storage.get_session(db, session_id)
    fitting.accept(db, session, clinician.id, body)
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/reject")
def reject_result(session_id: int, clinician: ClinicianDep, db: DbDep, live: LiveDep) -> SessionOut:
    """Keep the finished session's result on the session only: it never becomes the patient's
    θ. 409 unless finished and undecided."""
    session = storage.reject_result(db, session_id, clinician.id)
    storage.audit(db, "reject", clinician.id, patient_id=session.patient_id, session_id=session.id)
    db.commit()
    live.changed(db, session)
    return live.session_out(db, session)


@router.post("/{session_id}/hold")
def hold_theta(
    session_id: int, body: HoldIn, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    """Hold θ at `theta` (absent: the θ about to be applied) while running or paused; θ
    moves there at ≤ 0.1 a reach, and the personalizer still learns from every held reach."""
    theta = body.theta
    if theta is None:
        theta = storage.get_session(db, session_id).theta
    return _change_hold(db, live, session_id, clinician.id, theta)


@router.post("/{session_id}/release")
def release_theta(session_id: int, clinician: ClinicianDep, db: DbDep, live: LiveDep) -> SessionOut:
    """Return θ to the personalizer (at ≤ 0.1 a reach) while running or paused."""
    return _change_hold(db, live, session_id, clinician.id, None)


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


def note_out(db: Session, note: SessionNote) -> NoteOut:
    author = storage.get_clinician(db, note.clinician_id).display_name
    return NoteOut.model_validate(
        {c: getattr(note, c) for c in NoteOut.model_fields if c != "author"} | {"author": author}
    )


@router.post("/{session_id}/notes", status_code=status.HTTP_201_CREATED)
def add_note(session_id: int, body: NoteIn, clinician: ClinicianDep, db: DbDep) -> NoteOut:
    """A timestamped note on the session, signed by the clinician."""
    session = storage.get_session(db, session_id)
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
def list_notes(session_id: int, clinician: ClinicianDep, db: DbDep) -> list[NoteOut]:
    """The session's notes, oldest first."""
    storage.get_session(db, session_id)
    return [note_out(db, note) for note in storage.list_notes(db, session_id)]


@router.post("/{session_id}/device-token", status_code=status.HTTP_201_CREATED)
def issue_device_token(session_id: int, clinician: ClinicianDep, db: DbDep) -> DeviceToken:
    """A token for this session's task endpoints only, replacing any earlier one; shown once."""
    session = storage.get_session(db, session_id)
    token = storage.issue_device_token(db, session_id)
    storage.audit(
        db, "device-token", clinician.id, patient_id=session.patient_id, session_id=session_id
    )
    db.commit()
    return DeviceToken(token=token, task_url=f"/api/sessions/{session_id}/task")
