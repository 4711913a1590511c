"""The live stream a dashboard watches: a snapshot, then every change as it commits."""

import asyncio
import contextlib

from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

import storage
from backend.api.deps import (
    DashboardsDep,
    LiveDep,
    SessionId,
    SettingsDep,
    accept,
    signed_in,
)
from backend.api.deps import websocket_token as token_of
from backend.api.errors import STORAGE_UNAVAILABLE, close_unavailable, error_body
from backend.contracts import CloseCode
from backend.live import revocation
from backend.schemas import IterationOut

router = APIRouter(prefix="/api/sessions", tags=["live events"])


@router.websocket("/{session_id}/events")
async def events(
    websocket: WebSocket,
    session_id: SessionId,
    dashboards: DashboardsDep,
    live: LiveDep,
    settings: SettingsDep,
    since: int = 0,
) -> None:
    """A clinician's bearer token in the ``Authorization`` header or, from a browser, as the
    subprotocol ``bearer.<token>`` beside ``synergyfit``; ``since``: the last iteration index
    already seen. Sends ``{"type": "snapshot", "session", "iterations"}`` (iterations after
    `since`), then ``{"type": "iteration", "iteration", "session"}`` and
    ``{"type": "session", "session"}`` as they commit, with no gap and no repeat (a stream
    that would have one closes with `CloseCode.fell_behind` instead). Closes with
    `CloseCode.not_signed_in` when the sign-in ends meanwhile (signed out, the account
    deactivated or reactivated, its password reset), whichever process ended it, and with
    4000 + the status of a refusal (`CloseCode.of_status`)."""
    await accept(websocket)
    watcher = dashboards.watch(session_id)  # before the snapshot: nothing falls between
    grants: tuple[revocation.Grant, ...] = ()

    def snapshot() -> dict:
        nonlocal grants
        with websocket.app.state.open_db() as db:
            clinician, sign_in = signed_in(db, settings, token_of(websocket))
            grants = (revocation.clinician(clinician.id), revocation.sign_in(sign_in.token_id))
            session = storage.get_session(db, session_id, clinic_id=clinician.clinic_id)
            rows = [r for r in storage.list_iterations(db, session_id) if r.index > since]
            return {
                "type": "snapshot",
                "session": live.session_out(db, session).model_dump(mode="json"),
                "iterations": [IterationOut.from_row(r).model_dump(mode="json") for r in rows],
            }

    try:
        try:
            first = await run_in_threadpool(snapshot)
        except (HTTPException, storage.NotFound) as error:
            status_code, body = error_body(error)
            await websocket.send_json({"type": "error", "status": status_code, **body})
            await websocket.close(code=CloseCode.of_status(status_code))
            return
        except STORAGE_UNAVAILABLE as error:
            await close_unavailable(websocket, error)
            return
        await websocket.send_json(first)
        seen = max([since] + [row["index"] for row in first["iterations"]])
        revocations = websocket.app.state.revocations
        with revocations.held(*grants) as revoked:
            closed = asyncio.ensure_future(_wait_closed(websocket))
            while True:
                getter = asyncio.ensure_future(watcher.queue.get())
                await asyncio.wait({getter, closed, revoked}, return_when=asyncio.FIRST_COMPLETED)
                if closed.done() or revoked.done():
                    getter.cancel()
                    closed.cancel()
                    if revoked.done():
                        await websocket.close(CloseCode.not_signed_in, "this sign-in has ended")
                    return
                event = getter.result()
                if event is not None and event.index is not None:
                    if event.index <= seen:
                        continue
                    if event.index > seen + 1:  # one was missed (it arrived out of order)
                        event = None
                    else:
                        seen = event.index
                if event is None:
                    await websocket.close(
                        code=CloseCode.fell_behind, reason="fell behind: reconnect with since"
                    )
                    return
                await websocket.send_text(event.text)
    except WebSocketDisconnect:
        pass
    finally:
        dashboards.unwatch(session_id, watcher)


async def _wait_closed(websocket: WebSocket) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError):
        while True:
            await websocket.receive_text()
