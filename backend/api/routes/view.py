"""The 3D view of a session: the live viewer's address, and a replay behind a signed link.

The viewer's address carries a key minted for the clinician's sign-in and this session, good
for a few minutes (`backend.views.view_key`): the dashboard asks again before it expires. Its
host is the one the service is configured to be reached at (`Settings.public_host`), never
the request's ``Host`` header, which any client may set.

The replay opens in its own browser tab, which cannot send the dashboard's bearer header: a
signed-in clinician asks for a link (``POST …/replay-link``), valid for a few minutes and for
this session's replay only, and the tab opens it.
"""

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response, status
from fastapi.responses import HTMLResponse
from pydantic import BaseModel

import storage
from backend.api.deps import (
    ClinicianDep,
    DbDep,
    FittingSessionDep,
    SessionId,
    SettingsDep,
    SignInDep,
)
from backend.api.errors import ApiError
from backend.api.headers import REPLAY_POLICY
from backend.api.responses import RECORD, SIGNED_IN
from backend.api.security import InvalidToken, issue_link, link_clinician_id
from backend.contracts import AuditAction
from backend.views import view_key
from backend.views.replay import replay_html
from backend.views.view_key import ViewKey

router = APIRouter(prefix="/api/sessions", tags=["3D view"], responses=SIGNED_IN | RECORD)

REPLAY_LINK_MINUTES = 5


class View(BaseModel):
    url: str
    """The viser page showing this session (embed it in an iframe), at the configured host."""
    port: int
    path: str
    """The viewer's WebSocket path on `port` (a browser page builds the address from the host
    it was loaded from)."""
    expires_in: int
    """Seconds the key in `path` opens a viewer (an open viewer stays until its sign-in
    ends)."""


class Link(BaseModel):
    url: str
    """A path on this server that opens without a bearer header until it expires."""
    expires_in: int
    """Seconds."""


@router.get("/{session_id}/view")
def view(
    session: FittingSessionDep, sign_in: SignInDep, settings: SettingsDep, request: Request
) -> View:
    scene = request.app.state.scene
    view = ViewKey(sign_in.clinician_id, session.id, sign_in.token_id, sign_in.generation)
    path = scene.path(view)
    origin = f"{settings.reached_at()}:{scene.port}"
    return View(
        url=f"http://{origin}/?websocket=ws://{origin}{path}",
        port=scene.port,
        path=path,
        expires_in=view_key.MINUTES * 60,
    )


@router.post("/{session_id}/replay-link")
def replay_link(session: FittingSessionDep, clinician: ClinicianDep, settings: SettingsDep) -> Link:
    token = issue_link(
        "replay", session.id, clinician.id, settings.signing_key(), REPLAY_LINK_MINUTES
    )
    return Link(
        url=f"/api/sessions/{session.id}/replay?link={token}",
        expires_in=REPLAY_LINK_MINUTES * 60,
    )


@router.get(
    "/{session_id}/replay", response_class=Response, responses={200: {"content": {"text/html": {}}}}
)
def replay(
    session_id: SessionId, db: DbDep, settings: SettingsDep, link: Annotated[str, Query()] = ""
) -> HTMLResponse:
    """Every stored reach of the session animated from its trajectory, in one HTML file;
    ``link``: the token of a link from ``POST …/replay-link`` (issued only for a session of
    the clinician's clinic)."""
    try:
        clinician_id = link_clinician_id(link, "replay", session_id, settings.signing_key())
    except InvalidToken as error:
        raise ApiError(status.HTTP_401_UNAUTHORIZED, error.code, str(error)) from None
    session = storage.get_session(db, session_id)
    patient = storage.get_patient(db, session.patient_id)
    rows = list(storage.list_iterations(db, session_id, trajectories=True))
    storage.audit(
        db,
        AuditAction.export,
        clinician_id,
        patient_id=patient.id,
        session_id=session_id,
        detail={"format": "replay.html"},
    )
    db.commit()
    html = replay_html(session, rows, f"{patient.code} · session {session_id}")
    return HTMLResponse(
        html,
        headers={
            "Content-Disposition": f'inline; filename="session-{session_id}-replay.html"',
            "Content-Security-Policy": REPLAY_POLICY,
        },
    )
