"""The connected task: a VR application or device sends reaches and gets the next θ.

Two transports, the same messages (docs/device-protocol.md): REST ``POST …/reaches`` and the
WebSocket ``…/task``. Both authenticate with the session's device token (``Authorization:
Bearer`` or, for the WebSocket, ``?token=``), valid for this session's task endpoints only.
"""

import json
from typing import Annotated

from fastapi import (
    APIRouter,
    BackgroundTasks,
    Depends,
    HTTPException,
    WebSocket,
    WebSocketDisconnect,
)
from fastapi.concurrency import run_in_threadpool
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import ValidationError
from sqlalchemy.orm import Session

import storage
from backend import fitting
from backend.deps import DbDep, LiveDep, unauthorized
from backend.errors import error_body
from backend.schemas import ReachAnswer, ReachIn

router = APIRouter(prefix="/api/sessions", tags=["connected task"])
bearer = HTTPBearer(auto_error=False)


def check_device_token(db: Session, session_id: int, token: str | None) -> None:
    if not token:
        raise unauthorized("device-token-missing", "a device token is required")
    if not storage.device_token_matches(storage.get_session(db, session_id), token):
        raise unauthorized("device-token-wrong", "not a device token of this session")


def device(
    session_id: int,
    db: DbDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> None:
    """Refuses (401) a request without this session's device token, before reading its body."""
    check_device_token(db, session_id, credentials and credentials.credentials)


@router.post("/{session_id}/reaches", dependencies=[Depends(device)])
def post_reach(
    session_id: int, reach: ReachIn, live: LiveDep, background: BackgroundTasks
) -> ReachAnswer:
    """Record reach `iteration` and answer with the next iteration and θ (exactly once)."""
    recorded = live.record(session_id, reach)
    background.add_task(live.publish, recorded)  # once the answer is sent
    return recorded.answer


@router.get("/{session_id}/reaches/next", dependencies=[Depends(device)])
def next_reach(session_id: int, db: DbDep) -> ReachAnswer:
    """The iteration the server expects next and the θ to apply on it (where a REST device
    starts, and resumes after a lost answer)."""
    return fitting.answer(storage.get_session(db, session_id))


@router.websocket("/{session_id}/task")
async def task_socket(websocket: WebSocket, session_id: int, live: LiveDep) -> None:
    """On connect: the next iteration and θ; then one answer per reach message."""
    await websocket.accept()
    token = websocket.query_params.get("token")
    if (header := websocket.headers.get("authorization", "")).lower().startswith("bearer "):
        token = header[7:]

    def current() -> ReachAnswer:
        with websocket.app.state.sessions() as db:
            check_device_token(db, session_id, token)
            return fitting.answer(storage.get_session(db, session_id))

    try:
        first = await run_in_threadpool(current)
    except (HTTPException, storage.NotFound) as error:
        await _send_error(websocket, error)
        await websocket.close(code=4401 if isinstance(error, HTTPException) else 4404)
        return
    await run_in_threadpool(live.device_connected, session_id, +1)
    try:
        await websocket.send_text(_next(first))
        while True:
            text = await websocket.receive_text()
            try:
                reach = ReachIn.model_validate_json(text)
                recorded = await run_in_threadpool(live.record, session_id, reach)
            except (ValidationError, storage.StorageError) as error:
                await _send_error(websocket, error)
                continue
            await websocket.send_text(_next(recorded.answer))
            live.publish(recorded)  # after the answer, never before it
    except WebSocketDisconnect:
        pass
    finally:
        await run_in_threadpool(live.device_connected, session_id, -1)


def _next(answer: ReachAnswer) -> str:
    return f'{{"type":"next",{answer.model_dump_json()[1:]}'


async def _send_error(websocket: WebSocket, error: Exception) -> None:
    if isinstance(error, ValidationError):
        detail = json.loads(error.json(include_url=False, include_input=False))
        status_code, body = 422, {"code": "invalid-input", "detail": detail}
    else:
        status_code, body = error_body(error)
    await websocket.send_json({"type": "error", "status": status_code, **body})
