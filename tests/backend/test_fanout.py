"""Fan-out: the device's answer does not wait for anyone watching; events follow
the commit, in order; a subscriber that falls behind is dropped, never waited for."""

import asyncio
import contextlib
import dataclasses
import json
import queue
import threading
import time
from collections.abc import Callable

import storage
from backend.live.events import Dashboards, Watcher, announcement, parse_event
from backend.live.fanout import Event, Fanout, ThreadSubscriber
from backend.schemas import ReachIn
from tests.helpers import ADMIN_PASSWORD, connected_session, session_action

REACHES = 12
HOLD_S = 5.0


class Recorder:
    """A subscriber's handler that keeps what it got; `hold` makes it stop (a slow one)."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.hold = threading.Event()
        self.held = threading.Event()
        """Set once the handler is stuck in `hold`."""
        self.done = threading.Event()
        self.expect: int | None = None
        """Set `done` once this many events came, or"""
        self.until: Callable[[Event], bool] | None = None
        """once an event meets this."""

    def __call__(self, event: Event) -> None:
        if self.hold.is_set():
            self.held.set()
            give_up = time.monotonic() + HOLD_S  # a test that waited on it fails, not hangs
            while self.hold.is_set() and time.monotonic() < give_up:
                time.sleep(0.005)
        self.events.append(event)
        if self.expect is not None and len(self.events) >= self.expect:
            self.done.set()
        if self.until is not None and self.until(event):
            self.done.set()


def test_a_slow_subscriber_is_dropped_and_the_others_get_every_event_in_order():
    fanout = Fanout()
    slow, steady = Recorder(), Recorder()
    slow.hold.set()
    steady.expect = 50
    stuck = ThreadSubscriber("slow", slow, limit=3)
    watching = ThreadSubscriber("steady", steady, limit=100)
    fanout.subscribe(stuck)
    fanout.subscribe(watching)
    longest = 0.0
    for index in range(1, 51):
        started = time.perf_counter()
        fanout.publish(Event(7, f'{{"index": {index}}}', index))
        longest = max(longest, time.perf_counter() - started)
    assert steady.done.wait(5)
    assert [e.index for e in steady.events] == list(range(1, 51))
    assert stuck.dropped and not watching.dropped
    assert longest < 0.05  # publishing never waited for the stuck one
    slow.hold.clear()


def test_a_view_that_keeps_up_forgets_its_backlog_and_goes_on_from_the_newest():
    fanout = Fanout()
    view = Recorder()
    view.hold.set()
    feed = ThreadSubscriber("scene", view, limit=2, keep_up=True)
    fanout.subscribe(feed)
    fanout.publish(Event(1, "{}", 1))
    assert view.held.wait(5)  # event 1 is in the handler; 2..9 overflow its queue of 2
    for index in range(2, 10):
        fanout.publish(Event(1, "{}", index))
    view.expect = 3
    view.hold.clear()
    assert view.done.wait(5)
    # each time the queue was full it forgot what it held: 2-3, 4-5, 6-7
    assert [e.index for e in view.events] == [1, 8, 9] and not feed.dropped and feed.skipped == 6
    feed.close()


def test_a_subscriber_that_does_not_want_an_event_is_not_handed_it():
    fanout = Fanout()
    scene = Recorder()
    scene.until = lambda event: event.ended
    feed = ThreadSubscriber("scene", scene, limit=2, wants=lambda e: e.session_id == 2 or e.ended)
    fanout.subscribe(feed)
    for index in range(1, 10):  # session 1's reaches would overflow a queue of 2 were they sent
        fanout.publish(Event(1, "{}", index))
    fanout.publish(Event(2, "{}", 1))
    fanout.publish(Event(1, "{}", ended=True))
    assert scene.done.wait(5)
    assert [(e.session_id, e.index, e.ended) for e in scene.events] == [
        (2, 1, False),
        (1, None, True),
    ]
    assert feed.skipped == 0 and not feed.dropped
    feed.close()


def test_answers_do_not_wait_for_subscribers_and_events_follow_the_commit_in_order(
    client, auth, patient, tmp_path
):
    session_id, device = connected_session(client, auth, patient, iterations=REACHES)
    fanout = client.app.state.live.fanout
    open_db = client.app.state.open_db
    stored_at_event: list[bool] = []

    def check_stored(event: Event) -> None:
        if event.index is None:  # a change of the session alone (a device connected)
            return
        with open_db() as db:
            stored_at_event.append(storage.get_iteration(db, session_id, event.index) is not None)

    slow, steady = Recorder(), Recorder()
    slow.hold.set()
    # Done at the session's end, told after its last reach (a device connecting is told too)
    steady.until = lambda e: (
        e.index is None and json.loads(e.text)["session"]["state"] == "finished"
    )
    stuck = ThreadSubscriber("stuck", slow, limit=2)
    watching = ThreadSubscriber("steady", lambda e: (check_stored(e), steady(e)), limit=100)
    for subscriber in (stuck, watching):
        fanout.subscribe(subscriber)
    round_trips = []
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        assert ws.receive_json()["iteration"] == 1
        for index in range(1, REACHES + 1):
            started = time.perf_counter()
            ws.send_text(json.dumps({"iteration": index, "score": 100.0 + index}))
            answer = ws.receive_json()
            round_trips.append(time.perf_counter() - started)
            assert answer["type"] == "next" and answer["iteration"] == index + 1
    assert answer["state"] == "finished"
    assert steady.done.wait(10)
    iterations = [e.index for e in steady.events if e.index is not None]
    assert iterations == list(range(1, REACHES + 1))  # every reach, in order
    assert all(stored_at_event)  # an event is published only once its reach is committed
    assert json.loads(steady.events[-1].text)["session"]["state"] == "finished"
    assert stuck.dropped and slow.held.is_set()  # it fell behind at once and was dropped
    assert max(round_trips) < HOLD_S / 2  # no answer waited for the stuck subscriber
    slow.hold.clear()
    fanout.unsubscribe(watching)


def test_a_reach_event_says_of_the_reach_and_the_session_what_the_api_says(client, auth, patient):
    session_id, device = connected_session(client, auth, patient, iterations=REACHES)
    got = Recorder()
    got.until = lambda e: e.index == 3
    feed = ThreadSubscriber("events", got, wants=lambda e: e.index is not None)
    client.app.state.live.fanout.subscribe(feed)
    trajectory = {"t": [0.0, 0.5], "hand": [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]]}
    reaches = [
        {"iteration": 1, "score": 120.5, "trajectory": trajectory},
        {"iteration": 2, "end_error_cm": 4.2, "reach_time_s": 3.5},  # failed: repeated
        {"iteration": 3, "end_error_cm": 0.7, "reach_time_s": 1.25},
    ]
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        ws.receive_json()
        for reach in reaches:
            ws.send_text(json.dumps(reach))
            assert ws.receive_json()["type"] == "next"
        assert got.done.wait(10)
        session = client.get(f"/api/sessions/{session_id}", headers=auth).json()
        rows = client.get(f"/api/sessions/{session_id}/iterations", headers=auth).json()
    client.app.state.live.fanout.unsubscribe(feed)
    feed.close()
    told = [json.loads(e.text) for e in got.events]
    assert [t["iteration"] for t in told] == rows
    assert rows[1]["discard_reason"] and rows[0]["discard_reason"] is None
    assert told[-1]["session"] == session  # after the last reach, as the API says it
    assert json.loads(json.dumps(got.events[0].scene["trajectory"])) == trajectory


def test_a_reach_that_ends_its_session_tells_its_end_as_the_api_says_it_without_reading_it(
    client, auth, patient
):
    session_id, _ = connected_session(client, auth, patient, iterations=3)
    live = client.app.state.live
    for index in (1, 2):
        live.record(session_id, ReachIn(iteration=index, score=100.0 + index))
    open_db, opened = live._open_db, []
    live._open_db = lambda: opened.append(1) or open_db()
    try:
        recorded = live.record(session_id, ReachIn(iteration=3, score=103.0))
    finally:
        live._open_db = open_db
    reach, end = recorded.events
    assert recorded.answer.state == "finished" and reach.index == 3 and end.ended
    assert opened == []  # its end was stored with it: nothing to read back before the answer
    session = client.get(f"/api/sessions/{session_id}", headers=auth).json()
    assert session["state"] == "finished" and session["result"] is not None
    assert json.loads(end.text) == {"type": "session", "session": session}


def test_a_device_coming_and_going_is_told_as_the_api_says_it_decided_or_not(client, auth, patient):
    session_id, device = connected_session(client, auth, patient, iterations=3)
    live = client.app.state.live
    changes: queue.Queue[Event] = queue.Queue()
    feed = ThreadSubscriber("changes", changes.put, wants=lambda e: e.index is None)
    live.fanout.subscribe(feed)
    told, said = [], []

    def heard(change: Callable[[], object]) -> None:
        """`change` made: the session as its event tells it, and as the API says it then."""
        change()
        told.append(json.loads(changes.get(timeout=10).text)["session"])
        said.append(client.get(f"/api/sessions/{session_id}", headers=auth).json())

    def visit() -> None:
        """The device connects, then leaves."""
        with contextlib.ExitStack() as socket:
            url = f"/api/sessions/{session_id}/task"
            heard(lambda: socket.enter_context(client.websocket_connect(url, headers=device)))
            heard(socket.close)

    visit()  # to its running session
    for index in (1, 2):
        live.publish(live.record(session_id, ReachIn(iteration=index, score=100.0 + index)))
    heard(lambda: live.publish(live.record(session_id, ReachIn(iteration=3, score=103.0))))
    reason = "three reaches: a test"
    accept = {"password": ADMIN_PASSWORD, "override_reason": reason}
    heard(lambda: session_action(client, auth, {"id": session_id}, "accept", **accept))
    visit()  # to its decided session
    live.fanout.unsubscribe(feed)
    feed.close()
    assert [s["device_connected"] for s in said] == [True, False, False, False, True, False]
    assert [s["state"] for s in said] == ["running"] * 2 + ["finished"] * 4
    assert said[2]["accepted"] is None and said[-1]["accepted"] and said[-1]["signatures"]
    assert told == said


def test_a_reach_nobody_watches_is_published_without_being_encoded(client, auth, patient):
    session_id, _ = connected_session(client, auth, patient, iterations=REACHES)
    live = client.app.state.live
    recorded = live.record(session_id, ReachIn(iteration=1, score=101.0))
    live.publish(recorded)  # to every subscriber: the dashboards, the 3D scene, the live path
    (event,) = recorded.events
    assert "text" not in vars(event)  # nobody read it, so it was never encoded
    assert json.loads(event.text)["iteration"]["index"] == 1  # read, it is encoded then


def test_an_announced_event_is_the_same_event_in_the_other_process():
    trajectory = {"t": [0.0, 0.5], "hand": [[0.1, 0.2, 0.3], [0.2, 0.3, 0.4]]}
    reach = Event(
        4,
        '{"type":"iteration","iteration":{"index":7}}',
        7,
        scene={"index": 7, "trajectory": trajectory},
    )
    ended = Event(4, '{"type":"session","session":{"id":4,"state":"finished"}}', ended=True)
    for event in (reach, ended):
        assert parse_event(announcement(event)) == event
    big = dataclasses.replace(reach, scene={"trajectory": {"t": [0.125] * 2000}})
    assert parse_event(announcement(big)) == dataclasses.replace(big, scene=None)  # too long


def test_an_event_too_long_to_announce_makes_its_watchers_catch_up_from_storage():
    long = Event(3, json.dumps({"type": "session", "session": {"id": 3, "note": "x" * 9000}}))
    told = parse_event(announcement(long))
    assert told.session_id == 3 and told.missed and len(announcement(long)) < 100
    short = Event(3, json.dumps({"type": "session", "session": {"id": 3}}))
    assert parse_event(announcement(short)) == short

    async def watch_it() -> Watcher:
        dashboards = Dashboards(asyncio.get_running_loop())
        watcher = dashboards.watch(3)
        dashboards.offer(told)
        await asyncio.sleep(0.01)
        return watcher

    watcher = asyncio.run(watch_it())
    assert watcher.dropped and watcher.queue.get_nowait() is None  # its stream closes
