"""Live events for dashboards: every committed iteration and state change, per session.

Publishing never waits for a watcher: each watcher has a bounded queue, and one that falls
`QUEUE_LIMIT` events behind is dropped (its stream closes); it reconnects with ``since`` and
catches up from storage. So a slow watcher cannot slow a session, and none misses an event.
Publishers may be worker threads (the routes and reach handling run there): `publish` hands
the event to the event loop thread-safely.
"""

import asyncio
from collections import defaultdict
from typing import Any

QUEUE_LIMIT = 1000

Event = dict[str, Any]


class Watcher:
    def __init__(self) -> None:
        self.queue: asyncio.Queue[Event | None] = asyncio.Queue(QUEUE_LIMIT)
        self.dropped = False


class EventBus:
    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._watchers: dict[int, set[Watcher]] = defaultdict(set)

    def watch(self, session_id: int) -> Watcher:
        """Call on the event loop; events published after this reach the watcher."""
        watcher = Watcher()
        self._watchers[session_id].add(watcher)
        return watcher

    def unwatch(self, session_id: int, watcher: Watcher) -> None:
        self._watchers[session_id].discard(watcher)
        if not self._watchers[session_id]:
            del self._watchers[session_id]

    def watching(self, session_id: int) -> bool:
        """Whether anyone watches (any thread; a watcher arriving just after a False reads
        the event's iteration in its snapshot instead)."""
        return bool(self._watchers.get(session_id))

    def publish(self, session_id: int, event: Event) -> None:
        """From any thread."""
        self._loop.call_soon_threadsafe(self._deliver, session_id, event)

    def _deliver(self, session_id: int, event: Event) -> None:
        for watcher in list(self._watchers.get(session_id, ())):
            try:
                watcher.queue.put_nowait(event)
            except asyncio.QueueFull:
                watcher.dropped = True
                self.unwatch(session_id, watcher)
                watcher.queue.get_nowait()  # make room for the end-of-stream mark
                watcher.queue.put_nowait(None)
