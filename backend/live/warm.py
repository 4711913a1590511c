"""What the live path keeps warm between a session's reaches: its personalizer (on the
scalar update where its algorithm has one, `personalizer.one_session`) and, for a simulated
session, its task (the simulated person).

The stored states stay the truth: an entry is used only while the session row still holds
exactly the state text it was built from or wrote, so a reach recorded by another process,
a restart or any other change of a state is simply a miss, and the object is rebuilt from
the row. A session created in this process starts warm (`created`): its first reach does not
rebuild the personalizer it was just created with. An entry is taken out for the length of a
reach (an update that is then refused is never kept), and dropped when its session ends
(`drop`).
"""

import json
import threading
from collections import OrderedDict
from typing import Any

import personalizer
import storage
from backend.live import task_sources
from personalizer import base, one_session, task
from storage import FittingSession, LiveSession, TaskKind


def resumed(session: LiveSession | FittingSession, state: dict[str, Any]) -> base.Personalizer:
    """The personalizer of a session, from its tuning, its settings with its safe range
    (which the session's own columns hold), and the stored `state`."""
    algorithm, _ = personalizer.TUNINGS[session.tuning]
    safe = base.range_settings(algorithm.settings_type, task.SafeRange.of(session))
    settings = session.personalizer_settings | safe
    return one_session.resumed(session.tuning, settings, state)


class Warm:
    """Per session: (state text, object) of its personalizer and of its simulated task."""

    def __init__(self, limit: int = 4096) -> None:
        self._personalizers: OrderedDict[int, tuple[str, base.Personalizer]] = OrderedDict()
        self._tasks: OrderedDict[int, tuple[str, task_sources.SimulatedTask]] = OrderedDict()
        self._limit = limit
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._personalizers) + len(self._tasks)

    def personalizer(self, session: LiveSession) -> base.Personalizer:
        """The session's personalizer as its row says, taken out until `keep`."""
        with self._lock:
            entry = self._personalizers.pop(session.id, None)
        if entry is not None and entry[0] == session.personalizer_state:
            return entry[1]
        return resumed(session, json.loads(session.personalizer_state))

    def task(self, session: LiveSession) -> task_sources.SimulatedTask:
        """The session's simulated task as its row says, taken out until `keep`."""
        with self._lock:
            entry = self._tasks.pop(session.id, None)
        if entry is not None and entry[0] == session.task_state:
            return entry[1]
        return task_sources.simulated_task(
            TaskKind(session.task_kind), json.loads(session.task_state)
        )

    def created(self, session: FittingSession, p: base.Personalizer) -> None:
        """A session just created with personalizer `p`: kept on its scalar update, on the
        state as the row holds it, under the text the row holds (an algorithm without a
        scalar update is built at the first reach, as it would be anyway)."""
        scalar = one_session.SCALAR.get(p.kind)
        if scalar is None:
            return
        text = storage.stored_json(session.personalizer_state)
        self.keep(session.id, text, scalar(p.settings, json.loads(text)))

    def keep(
        self,
        session_id: int,
        state: str,
        p: base.Personalizer,
        task: tuple[str, task_sources.SimulatedTask] | None = None,
    ) -> None:
        """Keep what a stored reach left: the personalizer with its state text, the task too."""
        with self._lock:
            self._personalizers[session_id] = (state, p)
            if len(self._personalizers) > self._limit:
                self._personalizers.popitem(last=False)
            if task is not None:
                self._tasks[session_id] = task
                if len(self._tasks) > self._limit:
                    self._tasks.popitem(last=False)

    def drop(self, session_id: int) -> None:
        """The session ended: nothing of it is kept."""
        with self._lock:
            self._personalizers.pop(session_id, None)
            self._tasks.pop(session_id, None)
