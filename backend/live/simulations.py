"""Driving simulated sessions: one asyncio task per session this process holds the lease of.

Each running simulated session is driven by one process at a time, the holder of its lease
in the database (`storage.claim_simulations`). This process renews its leases every
`HEARTBEAT_S`, and takes over any running simulation without a live lease: one whose driver
died is continued here within `LEASE_S + HEARTBEAT_S`. A clean stop hands its sessions over
(releases the leases) instead of pausing them. A driver takes its session's reaches through
the live path (`Live.record`, in a worker thread, so the event loop never waits for the
database) at the session's pace, and stops when the session is no longer running, giving
its lease back so that a resume on any process can drive it at once.

Storage that cannot answer now (SQLite locked past its timeout, a full disk, PostgreSQL
away) never fails a simulated session and never loses or repeats a reach: nothing of the
failed reach was recorded, and the same reach is taken again from the stored task state.
Its driver pauses the session (`storage-unavailable`, recorded with the first write storage
takes again) and resumes it, trying `STORAGE_RETRIES` times, backing off from
`RETRY_FIRST_S` to at most `RETRY_MAX_S`; after that the session stays paused, with its
reason, for the clinician to resume. A lease this process holds without a driver (its
driver ended while storage was away) is driven again at the next heartbeat.
"""

import asyncio
import logging
import os
import secrets
import socket

from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from sqlalchemy.orm import Session, sessionmaker

import storage
from backend.live import lifecycle, task_sources
from backend.live.reach import Live
from storage import SessionState, TaskKind

log = logging.getLogger(__name__)

LEASE_S = 3.0
"""How long a lease lasts unless renewed."""
HEARTBEAT_S = 1.0
"""How often leases are renewed and orphaned simulations looked for."""
RETRY_FIRST_S, RETRY_MAX_S = 0.25, 5.0
"""A driver's wait before trying again after storage could not answer, doubled each time."""
STORAGE_RETRIES = 12
"""Tries (about 45 s) to pause and resume a session storage could not take a reach of,
before it waits, paused, for the clinician."""
STORAGE_UNAVAILABLE = (OperationalError, PoolTimeout)
"""What the database raises when it cannot answer now (it stored nothing)."""


class Simulations:
    def __init__(self, open_db: sessionmaker[Session], live: Live) -> None:
        self._open_db = open_db
        self._live = live
        self.driver = f"{socket.gethostname()[:30]}:{os.getpid()}:{secrets.token_hex(4)}"
        """This process's name on the leases it holds."""
        self._drivers: dict[int, asyncio.Task[None]] = {}
        self._rewake: set[int] = set()
        self._heartbeat: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def start(self) -> None:
        """Finish what a dead process left due, take the simulations nobody drives, and
        keep the leases alive."""
        self._loop = asyncio.get_running_loop()
        await asyncio.to_thread(self._finish_due)
        await self._take_over()
        self._heartbeat = asyncio.create_task(self._beat())

    async def stop(self) -> None:
        """A clean stop: end the drivers and hand their sessions to the other processes."""
        if self._heartbeat is not None:
            self._heartbeat.cancel()
        drivers = [*self._drivers.values(), *([self._heartbeat] if self._heartbeat else [])]
        for driver in drivers:
            driver.cancel()
        await asyncio.gather(*drivers, return_exceptions=True)
        await asyncio.to_thread(self._with_db, storage.release_leases, self.driver)

    def wake(self, session_id: int) -> None:
        """A session was started or resumed (any thread): drive it here if nobody does."""
        assert self._loop is not None
        self._loop.call_soon_threadsafe(asyncio.ensure_future, self._claim(session_id))

    # --- leases --------------------------------------------------------------------------------

    def _with_db(self, query, *args):
        with self._open_db() as db:
            return query(db, *args)

    def _finish_due(self) -> None:
        with self._open_db() as db:
            lifecycle.unfinished_after_restart(db, self._live.gate.writer)

    async def _claim(self, session_id: int) -> None:
        claimed = await asyncio.to_thread(
            self._with_db, storage.claim_simulations, self.driver, LEASE_S, session_id
        )
        if claimed or session_id in self._drivers:
            self._drive(session_id)

    async def _take_over(self) -> None:
        claimed = await asyncio.to_thread(
            self._with_db, storage.claim_simulations, self.driver, LEASE_S
        )
        for session_id in claimed:
            log.info("driving simulated session %s", session_id)
            self._drive(session_id)

    async def _beat(self) -> None:
        while True:
            await asyncio.sleep(HEARTBEAT_S)
            try:
                held = set(
                    await asyncio.to_thread(
                        self._with_db, storage.renew_leases, self.driver, LEASE_S
                    )
                )
                for session_id, driver in list(self._drivers.items()):
                    if session_id not in held and not driver.done():
                        log.warning(
                            "lost the lease of session %s: another process drives it", session_id
                        )
                        driver.cancel()
                for session_id in held - self._drivers.keys():
                    self._drive(session_id)  # a lease kept while its driver could not go on
                await self._take_over()
            except storage.StorageError:
                log.exception("could not renew the leases")
            except Exception as error:  # the database is away: try again next beat
                log.warning("lease heartbeat failed: %s", error)

    # --- driving -------------------------------------------------------------------------------

    def _drive(self, session_id: int) -> None:
        if session_id in self._drivers and not self._drivers[session_id].done():
            # A driver is mid-step; it may be about to stop (a pause that this resume undoes
            # came first): have it look again before it does.
            self._rewake.add(session_id)
        else:
            self._drivers[session_id] = asyncio.create_task(self._run(session_id))

    async def _run(self, session_id: int) -> None:
        try:
            session = await self._read_session(session_id)
            period = (
                1 / session.speed
                if session.speed
                else task_sources.REAL_TIME_PERIOD_S[TaskKind(session.task_kind)]
            )
            while True:
                try:
                    running = await asyncio.to_thread(self._step, session_id)
                except STORAGE_UNAVAILABLE as error:
                    running = await self._wait_for_storage(session_id, error)
                if running:
                    await asyncio.sleep(period)
                elif session_id in self._rewake:
                    self._rewake.discard(session_id)
                else:
                    break
        except asyncio.CancelledError:
            raise
        except Exception as error:  # a bug must fail the session loudly, not hang it
            log.exception("simulated session %s failed", session_id)
            await asyncio.to_thread(self._live.fail, session_id, repr(error))
        if self._drivers.get(session_id) is asyncio.current_task():
            del self._drivers[session_id]
            await asyncio.to_thread(
                self._with_db, storage.release_leases, self.driver, [session_id]
            )

    async def _read_session(self, session_id: int):
        """The session, once storage answers (tried again as a step is)."""
        retry_s = RETRY_FIRST_S
        while True:
            try:
                return await asyncio.to_thread(self._with_db, storage.read_session, session_id)
            except STORAGE_UNAVAILABLE:
                await asyncio.sleep(retry_s)
                retry_s = min(2 * retry_s, RETRY_MAX_S)

    async def _wait_for_storage(self, session_id: int, error: Exception) -> bool:
        """Pause the session for storage and resume it once storage answers (whether it runs
        on); after `STORAGE_RETRIES` tries, it is left paused once storage takes that."""
        retry_s = RETRY_FIRST_S
        for attempt in range(STORAGE_RETRIES):
            log.warning(
                "simulated session %s waits for storage (%s): try %d of %d in %.2g s",
                session_id,
                getattr(error, "orig", error),
                attempt + 1,
                STORAGE_RETRIES,
                retry_s,
            )
            await asyncio.sleep(retry_s)
            retry_s = min(2 * retry_s, RETRY_MAX_S)
            try:
                # Each is a no-op unless the session is as it expects: a clinician's pause or
                # stop meanwhile stands, and a pause made by an earlier try is resumed.
                await self._changed(lifecycle.pause_for_storage, session_id)
                return await self._changed(lifecycle.resume_after_storage, session_id)
            except STORAGE_UNAVAILABLE as again:
                error = again
        log.warning("simulated session %s pauses until a clinician resumes it", session_id)
        while True:  # it must not stay running without a driver
            try:
                await self._changed(lifecycle.pause_for_storage, session_id)
                return False
            except STORAGE_UNAVAILABLE:
                await asyncio.sleep(RETRY_MAX_S)

    async def _changed(self, change, session_id: int) -> bool:
        """The service's change of the session, committed and told (whether it was made)."""

        def change_and_tell() -> bool:
            with self._open_db() as db:
                changed = change(db, session_id, self._live.gate.writer)
                if changed is not None:
                    self._live.changed(db, changed)
                return changed is not None

        return await asyncio.to_thread(change_and_tell)

    def _step(self, session_id: int) -> bool:
        """One simulated reach, published; whether the session runs on."""
        try:
            recorded = self._live.record(session_id)
        except storage.WrongState:
            # Paused or stopped: nothing was recorded, and on resume the same reach is
            # simulated again from the stored task state.
            return False
        self._live.publish(recorded)
        return recorded.answer.state == SessionState.running
