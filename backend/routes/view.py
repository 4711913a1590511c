"""The 3D view of a session: the live viewer's address, and a self-contained replay."""

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse
from pydantic import BaseModel

import storage
from backend.deps import ClinicianDep, DbDep
from backend.replay import replay_html

router = APIRouter(prefix="/api/sessions", tags=["3D view"])


class View(BaseModel):
    url: str
    """The viser page showing this session (embed it in an iframe)."""
    port: int


@router.get("/{session_id}/view")
def view(session_id: int, request: Request, clinician: ClinicianDep, db: DbDep) -> View:
    storage.get_session(db, session_id)
    scene = request.app.state.scene
    host = request.url.hostname
    socket = f"ws://{host}:{scene.port}{scene.path(session_id)}"
    return View(url=f"http://{host}:{scene.port}/?websocket={socket}", port=scene.port)


@router.get("/{session_id}/replay", response_class=HTMLResponse)
def replay(session_id: int, clinician: ClinicianDep, db: DbDep) -> HTMLResponse:
    """Every stored reach of the session animated from its trajectory, in one HTML file."""
    session = storage.get_session(db, session_id)
    patient = storage.get_patient(db, session.patient_id)
    rows = list(storage.list_iterations(db, session_id))
    storage.audit(
        db,
        "export",
        clinician.id,
        patient_id=patient.id,
        session_id=session_id,
        detail={"format": "replay.html"},
    )
    db.commit()
    html = replay_html(session, rows, f"{patient.code} · session {session_id}")
    return HTMLResponse(
        html,
        headers={"Content-Disposition": f'inline; filename="session-{session_id}-replay.html"'},
    )
