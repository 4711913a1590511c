"""Fan-out: a committed change, as one value, handed to every subscriber.

A recorded reach is a value (`Event`): its JSON is encoded once, the first time it is read (a
dashboard of this process watches the session, or another process is told inside the reach's
transaction), and never again; a reach nobody watches is never encoded. After the commit, and
outside every lock, `Fanout.publish` offers it to each subscriber: the dashboards' event
streams (`backend.live.events`), the 3D scene, whoever else listens. Offering never waits: each
subscriber has its own bounded queue, and one whose queue is full is dropped (it says so by
refusing the offer), so a slow subscriber costs the device and the other subscribers nothing.

Across processes (PostgreSQL), the events come from `storage.notify` instead, in commit
order; see `Fanout.committed`.
"""

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Event:
    session_id: int
    encoded: str | Callable[[], str]
    """The JSON a dashboard is sent (`text`), or what encodes it when it is first read."""
    index: int | None = None
    """The iteration it reports; None for a change of the session alone."""
    missed: bool = False
    """Only that an event of the session could not be passed on (too long to announce):
    its watchers must catch up from storage."""
    scene: dict[str, Any] | None = None
    """What the 3D scene shows of a recorded reach (`events.scene_reach`): none of its
    subscribers reads the row again."""
    ended: bool = False
    """The session has ended: whoever keeps something per session may drop it."""

    @cached_property
    def text(self) -> str:
        """The JSON a dashboard is sent, encoded once (any thread: two threads reading it
        first at once may both encode it, to the same text)."""
        return self.encoded if isinstance(self.encoded, str) else self.encoded()


class Subscriber(Protocol):
    def offer(self, event: Event) -> bool:
        """Take `event` without waiting (from any thread); False: fallen behind, drop me."""
        ...


class Fanout:
    """The subscribers of one process, and where committed events are published.

    `cross_process`: events also reach other processes (PostgreSQL LISTEN/NOTIFY). Then
    every event, this process's own included, arrives through the listener, in the order of
    the commits across all processes, and `committed` publishes nothing itself.
    """

    def __init__(self, cross_process: bool = False) -> None:
        self.cross_process = cross_process
        self._subscribers: list[Subscriber] = []
        self._lock = threading.Lock()

    def subscribe(self, subscriber: Subscriber) -> None:
        with self._lock:
            self._subscribers = [*self._subscribers, subscriber]

    def unsubscribe(self, subscriber: Subscriber) -> None:
        with self._lock:
            self._subscribers = [s for s in self._subscribers if s is not subscriber]

    def committed(self, *events: Event) -> None:
        """Events whose transaction has committed: publish them (unless the listener will)."""
        if not self.cross_process:
            for event in events:
                self.publish(event)

    def publish(self, event: Event) -> None:
        """Offer `event` to every subscriber; drop those that refuse it. Any thread."""
        for subscriber in self._subscribers:  # a copy-on-write list: no lock to hold here
            if not subscriber.offer(event):
                log.warning("dropped a subscriber that fell behind: %r", subscriber)
                self.unsubscribe(subscriber)


class ThreadSubscriber:
    """A subscriber that handles events in its own thread, in order, from a bounded queue.

    `keep_up=False` (the default): when its queue is full it refuses the offer and is
    dropped, and its thread ends after what it already holds. `keep_up=True`, for a view
    that only ever shows the latest (the 3D scene): it forgets its backlog instead and goes
    on from the newest event. `wants`, asked in the publisher's thread, passes over an event
    the handler would do nothing with (a reach of a session nobody views) without handing it
    to the thread at all.
    """

    def __init__(
        self,
        name: str,
        handle: Callable[[Event], None],
        limit: int = 1000,
        *,
        keep_up: bool = False,
        wants: Callable[[Event], bool] | None = None,
    ) -> None:
        self.name = name
        self._wants = wants
        self.dropped = False
        self.skipped = 0
        """Events forgotten to keep up (`keep_up` only)."""
        self._handle = handle
        self._keep_up = keep_up
        self._queue: queue.Queue[Event | None] = queue.Queue(limit)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def __repr__(self) -> str:
        return f"ThreadSubscriber({self.name!r})"

    def offer(self, event: Event) -> bool:
        if self.dropped:
            return False
        if self._wants is not None and not self._wants(event):
            return True
        try:
            self._queue.put_nowait(event)
            return True
        except queue.Full:
            if not self._keep_up:
                self.dropped = True
                return False
        while True:  # keeping up: forget the backlog, keep the newest
            try:
                self._queue.get_nowait()
                self.skipped += 1
            except queue.Empty:
                break
        self._queue.put_nowait(event)
        return True

    def close(self, timeout_s: float = 5.0) -> None:
        """Handle what is queued, then end the thread."""
        self.dropped = True
        self._queue.put(None, timeout=timeout_s)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        while (event := self._queue.get()) is not None:
            try:
                self._handle(event)
            except Exception:  # one bad event must not end the subscriber
                log.exception("%s failed on an event of session %s", self.name, event.session_id)
            del event  # an idle thread keeps nothing of the last event (its session's end)
            if self.dropped and self._queue.empty():
                return
