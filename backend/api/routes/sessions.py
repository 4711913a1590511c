"""A fitting session: its state, iterations, lifecycle, hold, result, notes and device token.

Every route loads the session through `FittingSessionDep`: a session whose patient is of
another clinic is a 404, like one that does not exist.
"""

from typing import Annotated

from fastapi import APIRouter, Request, Response, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, LifecycleDep, LiveDep
from backend.api.paging import IdCursor, limit_query, page, paged
from backend.api.responses import LIFECYCLE, RECORD, SIGNED_IN, errors
from backend.api.signing import confirm_signature
from backend.contracts import AuditAction
from backend.live import revocation
from backend.schemas import (
    AcceptIn,
    DeviceToken,
    HoldIn,
    IterationOut,
    NoteIn,
    NoteOut,
    ProsthesisConfigurationOut,
    RejectIn,
    RevokeIn,
    SessionOut,
)
from storage import SessionNote

router = APIRouter(prefix="/api/sessions", tags=["sessions"], responses=SIGNED_IN | RECORD)


@router.get("/{session_id}")
def get_session(session: FittingSessionDep, db: DbDep, live: LiveDep) -> SessionOut:
    return live.session_out(db, session)


ITERATIONS_PAGE, ITERATIONS_MAX = 1000, 5000


@router.get("/{session_id}/iterations", responses=paged(ITERATIONS_PAGE, ITERATIONS_MAX))
def list_iterations(
    session: FittingSessionDep,
    db: DbDep,
    response: Response,
    limit: Annotated[int, limit_query(ITERATIONS_PAGE, ITERATIONS_MAX)] = ITERATIONS_PAGE,
    cursor: IdCursor = None,
) -> list[IterationOut]:
    """The session's reaches by index; in pages (`backend.api.paging`)."""
    rows = storage.list_iterations(db, session.id, after=cursor or 0, limit=limit + 1)
    return [IterationOut.from_row(row) for row in page(response, rows, limit, lambda r: r.index)]


@router.post("/{session_id}/start", responses=LIFECYCLE)
def start_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Start the session (409 with its state if it cannot, or with `other_session_id` while
    another session of the patient is running or paused)."""
    return lifecycle.start(db, session, clinician.id)


@router.post("/{session_id}/pause", responses=LIFECYCLE)
def pause_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Pause the session (409 with its state if it cannot)."""
    return lifecycle.pause(db, session, clinician.id)


@router.post("/{session_id}/resume", responses=LIFECYCLE)
def resume_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Resume the session (409 with its state if not)."""
    return lifecycle.resume(db, session, clinician.id)


@router.post("/{session_id}/stop", responses=LIFECYCLE)
def stop_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Stop the session before its plan; its result (from the reaches so far) is kept on it,
    and cannot be accepted (409 with its state if it already ended)."""
    return lifecycle.stop(db, session, clinician.id)


DECISION = LIFECYCLE | errors(401, 429)


@router.post("/{session_id}/accept", responses=DECISION)
async def accept_result(
    session: FittingSessionDep,
    body: AcceptIn,
    clinician: ClinicianDep,
    db: DbDep,
    lifecycle: LifecycleDep,
    request: Request,
) -> SessionOut:
    """Make the finished session's result (or `theta`, inside the range of θ the session
    applied) the patient's personalized θ, signed with the clinician's `password` (401
    `wrong-password`: nothing changed). 409 unless finished and undecided, or `needs-override`
    for a verdict other than converged without an `override_reason`; 422 for a θ outside the
    applied range."""
    await confirm_signature(request, db, clinician, body.password)
    return await run_in_threadpool(lifecycle.accept, db, session, clinician.id, body)


@router.post("/{session_id}/reject", responses=DECISION)
async def reject_result(
    session: FittingSessionDep,
    body: RejectIn,
    clinician: ClinicianDep,
    db: DbDep,
    lifecycle: LifecycleDep,
    request: Request,
) -> SessionOut:
    """Keep the finished session's result on the session only: it never becomes the patient's
    θ. Needs a `reason` and is signed with the `password` (401 `wrong-password`). 409 unless
    finished and undecided."""
    await confirm_signature(request, db, clinician, body.password)
    return await run_in_threadpool(lifecycle.reject, db, session, clinician.id, body)


@router.post("/{session_id}/revoke", responses=DECISION)
async def revoke_acceptance(
    session: FittingSessionDep,
    body: RevokeIn,
    clinician: ClinicianDep,
    db: DbDep,
    lifecycle: LifecycleDep,
    request: Request,
) -> SessionOut:
    """Undo the acceptance of the session's result, with a `reason`, signed with the
    `password` (401 `wrong-password`): the patient's personalized θ is again the one accepted
    before it, or none. 409 `not-accepted` when it was not accepted, or already revoked."""
    await confirm_signature(request, db, clinician, body.password)
    return await run_in_threadpool(lifecycle.revoke, db, session, clinician.id, body)


@router.post("/{session_id}/configure", status_code=status.HTTP_201_CREATED, responses=LIFECYCLE)
def configure_prosthesis(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> ProsthesisConfigurationOut:
    """Send the session's accepted θ to the patient's prosthesis (its serial on the record):
    the device of the session picks it up (`GET …/configure`, device token) and acknowledges
    it; until then `acknowledged_at` is null. 409 `not-accepted`, `superseded` (a later
    acceptance is the patient's θ now), or `no-prosthesis`."""
    return lifecycle.configure(db, session, clinician.id)


@router.post("/{session_id}/hold", responses=LIFECYCLE)
def hold_theta(
    session: FittingSessionDep,
    body: HoldIn,
    clinician: ClinicianDep,
    db: DbDep,
    lifecycle: LifecycleDep,
) -> SessionOut:
    """Hold θ at `theta` (absent: the θ about to be applied) while running or paused; θ
    moves there at the session's step, and the personalizer still learns from every held
    reach. 422 `invalid-range` for a θ outside the session's range."""
    return lifecycle.hold(db, session, clinician.id, body.theta)


@router.post("/{session_id}/release", responses=LIFECYCLE)
def release_theta(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Return θ to the personalizer (at the session's step) while running or paused."""
    return lifecycle.release(db, session, clinician.id)


@router.post("/{session_id}/archive", responses=LIFECYCLE)
def archive_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Take the session out of the patient's usual list, keeping every record (409 while it
    is running or paused: stop it first; or when already archived)."""
    return lifecycle.archive(db, session, clinician.id)


@router.post("/{session_id}/restore", responses=LIFECYCLE)
def restore_session(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, lifecycle: LifecycleDep
) -> SessionOut:
    """Bring an archived session back to the patient's usual list (409 when not archived)."""
    return lifecycle.restore(db, session, clinician.id)


def note_out(db: Session, note: SessionNote) -> NoteOut:
    author = storage.get_clinician(db, note.clinician_id).display_name
    return NoteOut.model_validate(
        {c: getattr(note, c) for c in NoteOut.model_fields if c != "author"} | {"author": author}
    )


@router.post("/{session_id}/notes", status_code=status.HTTP_201_CREATED, responses=LIFECYCLE)
def add_note(
    session: FittingSessionDep, body: NoteIn, clinician: ClinicianDep, db: DbDep
) -> NoteOut:
    """A timestamped note on the session, signed by the clinician, with the reach it was
    written at (the last one recorded; null before the first); 409 ``too-many-notes`` once
    the session holds `storage.results.MAX_NOTES`."""
    reach = session.next_iteration - 1 or None
    note = storage.add_note(db, session.id, clinician.id, body.text, reach)
    storage.audit(
        db,
        AuditAction.note,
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
    task socket is closed at once, in every process); shown once."""
    token = storage.issue_device_token(db, session.id)
    storage.audit(
        db,
        AuditAction.device_token,
        clinician.id,
        patient_id=session.patient_id,
        session_id=session.id,
    )
    revocation.announce(db, revocation.device(session.id))
    db.commit()
    request.app.state.revocations.revoke(revocation.device(session.id))
    return DeviceToken(token=token, task_url=f"/api/sessions/{session.id}/task")
