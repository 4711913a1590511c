"""A fitting session: its state, iterations, lifecycle and device token."""

from collections.abc import Callable

from fastapi import APIRouter, status
from sqlalchemy.orm import Session

import storage
from backend.deps import ClinicianDep, DbDep, RunnerDep
from backend.schemas import DeviceToken, IterationOut, SessionOut
from storage import FittingSession

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


@router.get("/{session_id}")
def get_session(
    session_id: int, clinician: ClinicianDep, db: DbDep, runner: RunnerDep
) -> SessionOut:
    return runner.session_out(storage.get_session(db, session_id))


@router.get("/{session_id}/iterations")
def list_iterations(session_id: int, clinician: ClinicianDep, db: DbDep) -> list[IterationOut]:
    storage.get_session(db, session_id)
    return [IterationOut.model_validate(row) for row in storage.list_iterations(db, session_id)]


def _lifecycle(action: str, change: Callable[[Session, int], FittingSession]) -> None:
    def route(session_id: int, clinician: ClinicianDep, db: DbDep, runner: RunnerDep) -> SessionOut:
        session = change(db, session_id)
        storage.audit(
            db, action, clinician.id, patient_id=session.patient_id, session_id=session.id
        )
        db.commit()
        runner.changed(session)
        return runner.session_out(session)

    route.__name__ = f"{action}_session"
    route.__doc__ = f"{action.capitalize()} the session (409 with its state if it cannot)."
    router.add_api_route(f"/{{session_id}}/{action}", route, methods=["POST"])


for _action, _change in (
    ("start", storage.start_session),
    ("pause", storage.pause_session),
    ("resume", storage.resume_session),
    ("stop", storage.stop_session),
):
    _lifecycle(_action, _change)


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
