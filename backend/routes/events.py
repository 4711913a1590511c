"""The live stream a dashboard watches: a snapshot, then every change as it commits."""

import asyncio
import contextlib

from fastapi import APIRouter, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

import storage
from backend.deps import DashboardsDep, LiveDep, SettingsDep, clinician_for_token
from backend.errors import error_body
from backend.schemas import IterationOut

router = APIRouter(prefix="/api/sessions", tags=["live events"])

FELL_BEHIND = 4000
"""Close code for a watcher that fell too far behind: reconnect with ``since``."""


@router.websocket("/{session_id}/events")
async def events(
    websocket: WebSocket,
    session_id: int,
    dashboards: DashboardsDep,
    live: LiveDep,
    settings: SettingsDep,
    since: int = 0,
) -> None:
    """``?token=`` a clinician's bearer token; ``since``: the last iteration index already
    seen. Sends ``{"type": "snapshot", "session", "iterations"}`` (iterations after
    `since`), then ``{"type": "iteration", "iteration", "session"}`` and
    ``{"type": "session", "session"}`` as they commit, with no gap and no repeat (a stream
    that would have one closes with `FELL_BEHIND` instead)."""
    await websocket.accept()
    watcher = dashboards.watch(session_id)  # before the snapshot: nothing falls between

    def snapshot() -> dict:
        with websocket.app.state.sessions() as db:
            clinician_for_token(db, settings, websocket.query_params.get("token", ""))
            session = storage.get_session(db, session_id)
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
            await websocket.close(code=4000 + status_code)
            return
        await websocket.send_json(first)
        seen = max([since] + [row["index"] for row in first["iterations"]])
        closed = asyncio.ensure_future(_wait_closed(websocket))
        while True:
            getter = asyncio.ensure_future(watcher.queue.get())
            await asyncio.wait({getter, closed}, return_when=asyncio.FIRST_COMPLETED)
            if closed.done():
                getter.cancel()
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
                await websocket.close(code=FELL_BEHIND, reason="fell behind: reconnect with since")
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
