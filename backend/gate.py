"""The write gate: one reach of a session at a time, and on SQLite one writer at a time.

Within a process, the session's lock keeps its reaches in order (the conditional writes in
`storage` keep them exactly once across processes too). SQLite has one writer at a time and
makes the others sleep and retry; taking turns here instead keeps the latency tail short.
The writer's turn covers only the statements that write and the commit: reading the session,
the personalizer's update and a finishing session's read of its reaches happen outside it.
Other databases need no turn.
"""

import contextlib
import threading
from collections import defaultdict
from contextlib import AbstractContextManager


class WriteGate:
    def __init__(self, sqlite: bool) -> None:
        self.writer: AbstractContextManager[object] = (
            threading.Lock() if sqlite else contextlib.nullcontext()
        )
        """Held while writing (SQLite); nothing elsewhere."""
        self._sessions: defaultdict[int, threading.Lock] = defaultdict(threading.Lock)

    def session(self, session_id: int) -> threading.Lock:
        """Held over one whole reach of that session."""
        return self._sessions[session_id]
