"""The session runner: drives simulated sessions and serialises reaches, in one process.

Made in the app's lifespan. Each running simulated session is one asyncio task that, at its
pace, takes the task's next reach and hands it to `fitting.apply_reach` in a worker thread, so
database work never blocks the event loop and many sessions run side by side. Connected
sessions need no task: their reaches arrive on the task endpoints and go through `submit`.
Every recorded iteration and state change is published on the `EventBus`.

One lock per session keeps its reaches in order within the process; the conditional writes
in `storage` keep them exactly once across processes too.
"""

import asyncio
import contextlib
import logging
import threading
from collections import Counter, defaultdict
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

import storage
from backend import fitting, tasks
from backend.events import EventBus
from backend.schemas import IterationOut, ReachAnswer, ReachIn, SessionOut
from storage import FittingSession, Iteration, SessionState, TaskKind

log = logging.getLogger(__name__)


class SessionRunner:
    def __init__(self, sessions: sessionmaker[Session], loop: asyncio.AbstractEventLoop) -> None:
        self._sessions = sessions
        self._loop = loop
        self.events = EventBus(loop)
        self._drivers: dict[int, asyncio.Task[None]] = {}
        self._rewake: set[int] = set()
        # SQLite has one writer at a time and makes the others sleep and retry; taking turns
        # here instead keeps the latency tail short. Other databases need no such turn.
        sqlite = sessions.kw["bind"].dialect.name == "sqlite"
        self._writer = threading.Lock() if sqlite else contextlib.nullcontext()
        self._locks: defaultdict[int, threading.Lock] = defaultdict(threading.Lock)
        self._devices: Counter[int] = Counter()
        self.on_iteration: list[Callable[[FittingSession, Iteration], None]] = []
        """Called (in a worker thread) after each recorded reach, e.g. by the 3D view."""

    # --- what routes call (from worker threads or the loop) ---------------------------------

    def session_out(self, db: Session, session: FittingSession) -> SessionOut:
        accepted = storage.accepted_theta_of(db, session) if session.accepted else None
        return SessionOut.from_row(
            session, accepted_theta=accepted, device_connected=self._devices[session.id] > 0
        )

    def publish(self, db: Session, session: FittingSession) -> None:
        """Tell the session's watchers its new state."""
        self.events.publish(session.id, {"type": "session", "session": self._dump(db, session)})

    def changed(self, db: Session, session: FittingSession) -> None:
        """A committed change of state: publish it, and drive a running simulation."""
        self.publish(db, session)
        if session.task_kind != TaskKind.connected and session.state == SessionState.running:
            self._loop.call_soon_threadsafe(self._drive, session.id)

    def submit(
        self, session_id: int, reach: ReachIn, task_state: dict[str, Any] | None = None
    ) -> ReachAnswer:
        """Apply one reach (blocking: call from a worker thread)."""
        with self._locks[session_id], self._writer, self._sessions() as db:
            answer, row = fitting.apply_reach(db, session_id, reach, task_state)
            if row is not None:
                session = storage.get_session(db, session_id)
                if self.events.watching(session_id):
                    self.events.publish(
                        session_id,
                        {
                            "type": "iteration",
                            "iteration": IterationOut.from_row(row).model_dump(mode="json"),
                            "session": self._dump(db, session),
                        },
                    )
                if session.state != SessionState.running:
                    self.publish(db, session)
                for hook in self.on_iteration:
                    hook(session, row)
        return answer

    def device_connected(self, session_id: int, connected: bool) -> None:
        self._devices[session_id] += 1 if connected else -1
        with self._sessions() as db:
            self.publish(db, storage.get_session(db, session_id))

    # --- lifespan -----------------------------------------------------------------------------

    async def start(self) -> None:
        """Resume what was running when the process last died."""

        def resume() -> list[int]:
            with self._sessions() as db:
                return [
                    s.id
                    for s in fitting.unfinished_after_restart(db)
                    if s.task_kind != TaskKind.connected
                ]

        for session_id in await asyncio.to_thread(resume):
            log.info("resuming simulated session %s", session_id)
            self._drive(session_id)

    async def stop(self) -> None:
        """A clean shutdown: stop the drivers, then pause every running session."""
        drivers = list(self._drivers.values())
        for driver in drivers:
            driver.cancel()
        await asyncio.gather(*drivers, return_exceptions=True)

        def pause_all() -> None:
            with self._sessions() as db:
                for session in storage.list_sessions(db, states=(SessionState.running,)):
                    storage.pause_session(db, session.id, "the service was shut down")
                    storage.audit(
                        db,
                        "pause",
                        None,
                        patient_id=session.patient_id,
                        session_id=session.id,
                        detail={"reason": "shutdown"},
                    )
                db.commit()

        await asyncio.to_thread(pause_all)

    # --- simulated sessions -------------------------------------------------------------------

    def _drive(self, session_id: int) -> None:
        if session_id in self._drivers and not self._drivers[session_id].done():
            # A driver is mid-step; it may be about to stop (a pause that this resume undoes
            # came first): have it look again before it does.
            self._rewake.add(session_id)
        else:
            self._drivers[session_id] = asyncio.create_task(self._run(session_id))

    async def _run(self, session_id: int) -> None:
        try:
            while True:
                period = await asyncio.to_thread(self._simulated_step, session_id)
                if period is None and session_id in self._rewake:
                    self._rewake.discard(session_id)
                    continue
                if period is None:
                    return
                await asyncio.sleep(period)
        except Exception as error:  # a bug must fail the session loudly, not hang it
            log.exception("simulated session %s failed", session_id)
            await asyncio.to_thread(self._fail, session_id, repr(error))

    def _simulated_step(self, session_id: int) -> float | None:
        """One simulated reach; the pause before the next, or None when not running."""
        with self._sessions() as db:
            session = storage.get_session(db, session_id)
            if session.state != SessionState.running:
                return None
            reach, task_state = tasks.simulated_reach(session)
            speed, kind = session.speed, session.task_kind
        try:
            answer = self.submit(session_id, reach, task_state)
        except storage.WrongState:
            # Paused or stopped between the check above and the write: nothing was recorded,
            # and on resume the same reach is simulated again from the stored task state.
            return None
        if answer.state != SessionState.running:
            return None
        return 1 / speed if speed else tasks.REAL_TIME_PERIOD_S[kind]

    def _fail(self, session_id: int, failure: str) -> None:
        with self._sessions() as db:
            session = storage.fail_session(db, session_id, failure)
            db.commit()
            self.publish(db, session)

    def _dump(self, db: Session, session: FittingSession) -> dict[str, Any]:
        return self.session_out(db, session).model_dump(mode="json")
