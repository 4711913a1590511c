"""Live events for dashboards: every committed iteration and state change, per session.

An event's JSON is encoded once (`iteration_event`, `session_event`): a reach's when it is
first read (nobody reads a reach nobody watches), a session change's when it is made;
`Dashboards` is the fan-out's subscriber that hands it to each dashboard watching that session.
Handing over never waits for a watcher: each watcher has a bounded queue, and one that falls
`QUEUE_LIMIT` events behind is dropped (its stream closes); it reconnects with ``since`` and
catches up from storage. So a slow watcher cannot slow a session, and none misses an event.
"""

import asyncio
from collections import defaultdict
from collections.abc import Mapping
from typing import Any

import msgspec

from backend.live.fanout import Event
from backend.schemas import IterationOut, SessionOut
from storage import ENDED_STATES, LiveSession, notify

QUEUE_LIMIT = 1000
_ENCODER = msgspec.json.Encoder()
_DECODER = msgspec.json.Decoder()


def scene_reach(row: Mapping[str, Any], speed: float | None) -> dict[str, Any]:
    """What the 3D scene shows of a reach: the reach itself, its trajectory, and how fast to
    play it (the session's speed)."""
    return {
        "index": row["index"],
        "theta": row["theta"],
        "score": row["score"],
        "end_error_cm": row["end_error_cm"],
        "reach_time_s": row["reach_time_s"],
        "trajectory": row["trajectory"],
        "speed": speed,
    }


def iteration_event(row: Mapping[str, Any], session: LiveSession, device_connected: bool) -> Event:
    """``{"type": "iteration", "iteration", "session"}`` for a just-recorded reach (its row,
    and the session after it), with what the 3D scene shows of it beside (not in the
    dashboards' text). The fields are the API's (`IterationOut`, `SessionOut`), encoded in
    one pass without validating again what storage already checked, when first read."""

    def encoded() -> str:
        fields = {
            "type": "iteration",
            "iteration": IterationOut.fields_of(row),
            "session": SessionOut.fields_of(
                session, accepted_theta=None, device_connected=device_connected
            ),
        }
        return _ENCODER.encode(fields).decode()

    return Event(session.id, encoded, row["index"], scene=scene_reach(row, session.speed))


def session_event(session: SessionOut) -> Event:
    """``{"type": "session", "session"}`` for a change of the session's state."""
    return Event(session.id, _session_text(session), ended=session.state in ENDED_STATES)


def undecided_event(session: LiveSession, device_connected: bool) -> Event:
    """`session_event` of a session whose result has no decision (none accepted or rejected:
    no signature, nothing superseded), from its value (`storage.LiveSession`): what the API
    says of it, without the ORM's reads. A reach that ends its session builds it from the
    session as that reach stores it (`lifecycle.ending_with`)."""
    fields = SessionOut.fields_of(session, accepted_theta=None, device_connected=device_connected)
    return session_event(SessionOut.model_validate(fields))


def _session_text(session: SessionOut) -> str:
    return f'{{"type":"session","session":{session.model_dump_json()}}}'


def announcement(event: Event) -> str:
    """What the other processes are told (`parse_event` reads it back): a line that says
    whose event it is (session, iteration, ended or missed), the event's own text as the
    dashboards get it, and the scene's part when it fits in a notification. So a listening
    process builds the event without decoding, or encoding again, the dashboards' JSON, and
    decodes only the scene's part. An event too long even without the scene's part is told
    as missed: its watchers catch up from storage."""
    head = f"{event.session_id} {'-' if event.index is None else event.index}"
    told = f"{head} {'e' if event.ended else '-'}\n{event.text}"
    if event.scene is not None:
        with_scene = f"{told}\n{_ENCODER.encode(event.scene).decode()}"
        if len(with_scene.encode()) <= notify.MAX_PAYLOAD_BYTES:
            return with_scene
    if len(told.encode()) <= notify.MAX_PAYLOAD_BYTES:
        return told
    return f"{event.session_id} - m\n{{}}"


def parse_event(told: str) -> Event:
    """The event a process announced (`announcement`)."""
    head, _, rest = told.partition("\n")
    session_id, index, flag = head.split(" ")
    text, _, scene = rest.partition("\n")  # the dashboards' JSON holds no line break
    return Event(
        int(session_id),
        text,
        None if index == "-" else int(index),
        missed=flag == "m",
        scene=_DECODER.decode(scene) if scene else None,
        ended=flag == "e",
    )


class Watcher:
    def __init__(self) -> None:
        self.queue: asyncio.Queue[Event | None] = asyncio.Queue(QUEUE_LIMIT)
        self.dropped = False


class Dashboards:
    """The fan-out's subscriber for dashboards: per session, the watchers' queues.

    The watchers live on the event loop; `offer` (any thread) passes each event there.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._watchers: dict[int, set[Watcher]] = defaultdict(set)

    def __len__(self) -> int:
        """Sessions watched here."""
        return len(self._watchers)

    def watch(self, session_id: int) -> Watcher:
        """Call on the event loop; events published after this reach the watcher."""
        watcher = Watcher()
        self._watchers[session_id].add(watcher)
        return watcher

    def unwatch(self, session_id: int, watcher: Watcher) -> None:
        self._watchers[session_id].discard(watcher)
        if not self._watchers[session_id]:
            del self._watchers[session_id]

    def offer(self, event: Event) -> bool:
        # A watcher arriving just after this check reads the event in its snapshot instead.
        if self._watchers.get(event.session_id):
            self._loop.call_soon_threadsafe(self._deliver, event)
        return True

    def drop_all(self) -> None:
        """Close every stream (from any thread): events may have been missed, so each
        dashboard reconnects with ``since`` and catches up from storage."""
        self._loop.call_soon_threadsafe(self._drop_all)

    def _drop_all(self) -> None:
        for session_id, watchers in list(self._watchers.items()):
            for watcher in list(watchers):
                self._drop(session_id, watcher)

    def _deliver(self, event: Event) -> None:
        for watcher in list(self._watchers.get(event.session_id, ())):
            if event.missed:  # it must catch up from storage
                self._drop(event.session_id, watcher)
                continue
            try:
                watcher.queue.put_nowait(event)
            except asyncio.QueueFull:
                self._drop(event.session_id, watcher)

    def _drop(self, session_id: int, watcher: Watcher) -> None:
        watcher.dropped = True
        self.unwatch(session_id, watcher)
        if watcher.queue.full():
            watcher.queue.get_nowait()  # make room for the end-of-stream mark
        watcher.queue.put_nowait(None)
