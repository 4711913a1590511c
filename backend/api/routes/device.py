"""The connected task: a VR application or device sends reaches and gets the next θ.

Two transports, the same messages (docs/device-protocol.md): REST ``POST …/reaches`` and the
WebSocket ``…/task``. Both authenticate with the session's device token, valid for this
session's task endpoints only: ``Authorization: Bearer``, or for a WebSocket client that
cannot set headers the subprotocol ``bearer.<token>`` beside ``synergyfit``. Never in the
URL, which servers and proxies write to their logs. An unknown session and a wrong token get
the same 401, so a caller without a token learns nothing about which sessions exist.
"""

import asyncio
import json
import time
from collections.abc import Callable
from functools import partial
from typing import Annotated

from fastapi import (
    APIRouter,
    BackgroundTasks,
    Depends,
    HTTPException,
    Response,
    WebSocket,
    WebSocketDisconnect,
    status,
)
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import ValidationError
from sqlalchemy.orm import Session

import storage
from backend.api.deps import (
    DbDep,
    LifecycleDep,
    LiveDep,
    SessionId,
    accept,
    unauthorized,
    websocket_token,
)
from backend.api.errors import STORAGE_UNAVAILABLE, close_unavailable, error_body
from backend.api.responses import DEVICE_ERRORS
from backend.contracts import CloseCode, ErrorCode
from backend.live import revocation, step
from backend.live.reach import Recorded
from backend.schemas import (
    ConfiguredIn,
    ConfigureOut,
    ProsthesisConfigurationOut,
    ReachAnswer,
    ReachIn,
)
from storage import SessionState

router = APIRouter(prefix="/api/sessions", tags=["connected task"])
bearer = HTTPBearer(auto_error=False)

POLICY_VIOLATION = 1008
"""Close code (RFC 6455) of a task socket that sent more refused messages than it may."""


class RefusalBudget:
    """The refused messages a task socket may send: `burst` at once, then `per_s` a second
    (a device that follows the protocol is refused once after a lost answer, not in a
    stream); past it the socket is closed with `POLICY_VIOLATION`."""

    def __init__(self, burst: int = 20, per_s: float = 2.0) -> None:
        self.burst, self.per_s = burst, per_s
        self._left, self._at = float(burst), time.monotonic()

    def spend(self) -> bool:
        """Count one refusal; False once the budget is spent."""
        now = time.monotonic()
        self._left = min(self.burst, self._left + (now - self._at) * self.per_s)
        self._at = now
        if self._left < 1:
            return False
        self._left -= 1
        return True


def refuse_unless(token: str | None, matches: Callable[[str], bool]) -> None:
    """401 without a token, or with one that is not the session's."""
    if not token:
        raise unauthorized(ErrorCode.device_token_missing, "a device token is required")
    if not matches(token):
        raise unauthorized(ErrorCode.device_token_wrong, "not a device token of this session")


def check_device_token(db: Session, session_id: int, token: str | None) -> None:
    refuse_unless(token, lambda t: storage.device_token_matches(db, session_id, t))


def check_token_of(session: storage.LiveSession | None, token: str | None) -> None:
    """`check_device_token` on the session as a reach reads it (None: no such session)."""
    refuse_unless(
        token,
        lambda t: session is not None and storage.token_hash_matches(session.device_token_hash, t),
    )


def device(
    session_id: SessionId,
    db: DbDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> None:
    """Refuses (401) a request without this session's device token, before reading its body."""
    check_device_token(db, session_id, credentials and credentials.credentials)


@router.post("/{session_id}/reaches", dependencies=[Depends(device)], responses=DEVICE_ERRORS)
def post_reach(
    session_id: SessionId, reach: ReachIn, live: LiveDep, background: BackgroundTasks
) -> ReachAnswer:
    """Record reach `iteration` and answer with the next iteration and θ (exactly once)."""
    recorded = live.record(session_id, reach)
    background.add_task(live.publish, recorded)  # once the answer is sent
    background.add_task(live.device_polled, session_id)
    return recorded.answer


@router.get("/{session_id}/reaches/next", dependencies=[Depends(device)], responses=DEVICE_ERRORS)
def next_reach(
    session_id: SessionId, db: DbDep, live: LiveDep, background: BackgroundTasks
) -> ReachAnswer:
    """The iteration the server expects next and the θ to apply on it (where a REST device
    starts, and resumes after a lost answer; asked every second or two while it waits, it
    keeps the device shown as connected)."""
    background.add_task(live.device_polled, session_id)
    return step.answer(storage.get_session(db, session_id))


@router.get(
    "/{session_id}/configure",
    dependencies=[Depends(device)],
    responses=DEVICE_ERRORS | {204: {"description": "Nothing to configure"}},
)
def pending_configure(session_id: SessionId, db: DbDep) -> Response:
    """The θ to hold from now on (`configure`), when a clinician sent the session's accepted
    θ to the prosthesis and the device has not acknowledged it yet; else 204."""
    pending = storage.pending_configuration(db, session_id)
    if pending is None:
        return Response(status_code=status.HTTP_204_NO_CONTENT)
    message = ConfigureOut(
        configuration=pending.id,
        theta=pending.theta,
        session=session_id,
        decision=pending.signature_id,
        serial=pending.serial,
    )
    return Response(message.model_dump_json(), media_type="application/json")


@router.post("/{session_id}/configured", dependencies=[Depends(device)], responses=DEVICE_ERRORS)
def acknowledge_configure(
    session_id: SessionId, body: ConfiguredIn, db: DbDep, lifecycle: LifecycleDep
) -> ProsthesisConfigurationOut:
    """The device's acknowledgement: the prosthesis (`serial`, which must be the one the θ was
    sent to: else 409 `wrong-prosthesis`) holds the configuration's θ from now on. Once."""
    return lifecycle.configured(db, session_id, body)


@router.websocket("/{session_id}/task")
async def task_socket(websocket: WebSocket, session_id: SessionId, live: LiveDep) -> None:
    """On connect: the next iteration and θ; then one answer per reach message. Each reach is
    checked against the session's current token, and issuing a new token closes this socket
    (`CloseCode.not_signed_in`) at once."""
    await accept(websocket)
    token = websocket_token(websocket)
    threads = websocket.app.state.reach_threads  # the reaches' own, as cheap to hand to

    def current() -> ReachAnswer:
        session = live.read(session_id)  # as a reach reads it: one raw statement
        check_token_of(session, token)
        return step.answer(session)

    def submit(reach: ReachIn) -> Recorded:
        return live.record(
            session_id, reach, authorize=lambda session: check_token_of(session, token)
        )

    try:
        first = await threads.run(current)
    except HTTPException as error:
        await _send_error(websocket, error)
        await websocket.close(code=CloseCode.not_signed_in)
        return
    except STORAGE_UNAVAILABLE as error:
        await close_unavailable(websocket, error)
        return
    refusals = RefusalBudget()
    heard = first.state  # the session's state as the device last heard it
    try:
        await threads.run(partial(live.device_connected, session_id))
        with websocket.app.state.revocations.held(revocation.device(session_id)) as revoked:
            await websocket.send_text(_next(first))
            while True:
                text = await _receive_unless(websocket, revoked)
                if text is None:
                    await websocket.close(CloseCode.not_signed_in, "a new device token was issued")
                    return
                try:
                    reach = ReachIn.model_validate_json(text)
                    recorded = await threads.run(partial(submit, reach))
                except (ValidationError, storage.StorageError) as error:
                    if isinstance(error, storage.WrongState):  # paused, or ended, meanwhile
                        heard = SessionState(error.state)
                    await _send_error(websocket, error)
                    if not refusals.spend():
                        await websocket.close(POLICY_VIOLATION, "too many refused messages")
                        return
                    continue
                except HTTPException as error:
                    await _send_error(websocket, error)
                    await websocket.close(code=CloseCode.not_signed_in)
                    return
                await websocket.send_text(_next(recorded.answer))
                heard = recorded.answer.state
                live.publish(recorded)  # after the answer, never before it
    except STORAGE_UNAVAILABLE as error:
        await close_unavailable(websocket, error)
    except WebSocketDisconnect:
        pass
    finally:  # a cancelled handler still counts its device gone (`Handoff.run`)
        await threads.run(partial(live.device_left, session_id, heard))


def _next(answer: ReachAnswer) -> str:
    return f'{{"type":"next",{answer.model_dump_json()[1:]}'


async def _receive_unless(websocket: WebSocket, revoked: asyncio.Future[object]) -> str | None:
    """The next text message, or None once `revoked` is done (it cancels the read: this runs
    for every reach, so it waits on one future, not on a set of them). A binary frame is
    answered as a message that is not JSON (it is not one)."""
    if revoked.done():
        return None
    receiving = asyncio.ensure_future(websocket.receive())

    def stop(_: object) -> None:
        receiving.cancel()

    revoked.add_done_callback(stop)
    try:
        message = await receiving
    except asyncio.CancelledError:
        if revoked.done():
            return None
        raise
    finally:
        revoked.remove_done_callback(stop)
    if message["type"] == "websocket.disconnect":
        raise WebSocketDisconnect(message.get("code", CloseCode.normal))
    return message.get("text") or ""


async def _send_error(websocket: WebSocket, error: Exception) -> None:
    if isinstance(error, ValidationError):
        detail = json.loads(error.json(include_url=False, include_input=False))
        status_code, body = 422, {"code": ErrorCode.invalid_input, "detail": detail}
    else:
        status_code, body = error_body(error)
    await websocket.send_json({"type": "error", "status": status_code, **body})
