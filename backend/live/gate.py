"""The write gate: one reach of a session at a time, and one writer at a time on SQLite and
where reaches are announced to other processes (PostgreSQL), with the reaches that wait for
the writer's turn committed together.

Within a process, the session's lock keeps its reaches in order (the conditional writes in
`storage` keep them exactly once across processes too). SQLite has one writer at a time and
makes the others sleep and retry; taking turns here instead keeps the latency tail short.
The writer's turn covers only the statements that write and the commit: reading the session,
the personalizer's update and a finishing session's read of its reaches happen outside it.

Group commit: a durable commit is an fsync, and one writer at a time could commit no more
reaches a second than the disk does fsyncs. A reach queues its write; the first reach queued
while no thread leads leads: it takes the writer's turn and writes every queued reach in one
transaction (`storage.record_iterations`), then wakes each of them, and wakes the first reach
queued meanwhile to lead the next turn. So the reaches that queued during one fsync share the
next one, and each waits for its own wake-up only: a reach already written never queues for
the writer's turn again just to learn it was (with 100 devices, most of the reaches waiting
for the turn had been written, and each took it in turn, behind the next batch's fsync).
Each reach is still answered only after the commit that stored it.
PostgreSQL commits concurrent transactions side by side, but not those that notify: each
holds the database's notification lock from its commit until its fsync is done, so that
notifications arrive in commit order, and reaches announced inside their own transactions
(`announcing`) committed one fsync at a time, across all the processes. Grouped, they share it.
The writer writes on a connection of the gate's own, kept open (`own_connection`): a reach
gives its pooled connection back before it waits for the writer's turn, so the reaches that
wait hold no connection (at 100 devices they had emptied the pool, and the connections
beyond it were opened and closed again reach after reach), and the writer's page cache is
changed only by its own commits, not made cold by every other connection's. Without a turn
(PostgreSQL, no announcement) each reach commits on the caller's connection.
"""

import contextlib
import threading
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager

from sqlalchemy.orm import Session

import storage


class _Queued:
    __slots__ = ("_woken", "done", "recording", "refusal")

    def __init__(self, recording: storage.Recording) -> None:
        self.recording = recording
        self.done = False
        self.refusal: BaseException | None = None
        self._woken = threading.Lock()
        self._woken.acquire()

    def wait(self) -> None:
        """Until `wake`: the reach is written, or its thread is to write the next batch."""
        self._woken.acquire()

    def wake(self) -> None:
        self._woken.release()


class WriteGate:
    def __init__(
        self,
        sqlite: bool,
        own_connection: Callable[[], storage.Raw] | None = None,
        *,
        announcing: bool = False,
    ) -> None:
        """`announcing`: each reach's write notifies other processes (PostgreSQL). With it, or
        on SQLite, writers take turns and group; `own_connection` opens the connection the
        writer writes on, once, when first needed; without it the writer writes on the
        connection of the reach that has the turn."""
        self._group = sqlite or announcing
        self.writer: AbstractContextManager[object] = (
            threading.Lock() if self._group else contextlib.nullcontext()
        )
        """Held while writing (when writers take turns); nothing elsewhere."""
        self._open_own = own_connection if self._group else None
        self._own: storage.Raw | None = None
        self._queue: list[_Queued] = []
        self._leading = False
        """A thread leads: it writes the queue, or is woken to write it next."""
        self._queue_lock = threading.Lock()
        self._turns: dict[int, threading.Lock] = {}

    def session(self, session_id: int) -> threading.Lock:
        """Held over one whole reach of that session."""
        with self._queue_lock:
            return self._turns.setdefault(session_id, threading.Lock())

    def forget(self, session_id: int) -> None:
        """The session ended: its turn is no longer kept (a late reach gets a new one, and
        storage refuses it)."""
        with self._queue_lock:
            self._turns.pop(session_id, None)

    def __len__(self) -> int:
        """Sessions whose turn is kept."""
        with self._queue_lock:
            return len(self._turns)

    @property
    def waiting(self) -> int:
        """Reaches queued for the next group commit."""
        with self._queue_lock:
            return len(self._queue)

    @property
    def writes_on_its_own(self) -> bool:
        """The writer writes on the gate's own connection: `record` needs none of the caller."""
        return self._open_own is not None

    def record(self, db: Session | storage.Raw | None, recording: storage.Recording) -> None:
        """`storage.record_iteration`, committed with whatever else is queued (in turns).
        Returns once the reach is durable; raises its refusal (or the storage trouble).
        `db` is the caller's connection, None when the gate `writes_on_its_own`."""
        if not self._group:
            storage.record_iteration(db, recording)
            return
        queued = _Queued(recording)
        with self._queue_lock:
            self._queue.append(queued)
            leads, self._leading = not self._leading, True
        if not leads:
            queued.wait()
        if not queued.done:
            self._write_queued(db)
        if queued.refusal is not None:
            raise queued.refusal

    def _write_queued(self, db: Session | storage.Raw | None) -> None:
        """The turn of the thread that leads: every queued reach, its own among them, in one
        commit; then each is woken, and the first reach queued meanwhile leads the next."""
        with self.writer:
            with self._queue_lock:
                batch, self._queue = self._queue, []
            refusals: Sequence[BaseException | None]
            try:
                refusals = storage.record_iterations(
                    self._writing_on(db), [q.recording for q in batch]
                )
            except BaseException as trouble:  # each reach raises it: none waits for ever
                refusals = [trouble] * len(batch)
                self._close_own()  # the next turn writes on a new one
        for q, refusal in zip(batch, refusals, strict=True):
            q.refusal, q.done = refusal, True
        with self._queue_lock:
            following = self._queue[0] if self._queue else None
            self._leading = following is not None
        for q in batch:
            q.wake()
        if following is not None:
            following.wake()

    def _writing_on(self, db: Session | storage.Raw | None) -> Session | storage.Raw:
        """The connection the writer writes on (in the writer's turn)."""
        if self._open_own is None:
            assert db is not None
            return db
        if self._own is None:
            self._own = self._open_own()
        return self._own

    def close(self) -> None:
        """Give the writer's own connection back (at shutdown)."""
        with self.writer:
            self._close_own()

    def _close_own(self) -> None:
        if self._own is not None:
            self._own.close()
            self._own = None
