"""The live path of one reach, top to bottom: `Live.record` is its only orchestrator.

    device route / simulated driver
      │  Live.record (a worker thread, never the event loop), in the session's turn
      ├─ storage.read_session ─────────── one frozen LiveSession (one statement)
      ├─ warm: its personalizer (and simulated task) as that row says, kept from the last reach
      ├─ step.step_reach ──────────────── pure: row to store, next session, answer, end/pause
      ├─ events built once ────────────── the dashboards' JSON and the scene's part beside it
      │                                   (and the session's end, from values, when it ends)
      ├─ gate.record ──────────────────── group commit (on the writer's own connection, the
      │                                   reach's given back; SQLite, and PostgreSQL whose
      │                                   announced reaches commit one at a time otherwise), the
      │                                   reach's announcement in it, and the session's end
      │                                   and its announcement when the reach ends it
      ├─ lifecycle pause / confident end ─ when the step says so (its own commit)
      ▼
    the answer: the device's WebSocket or REST reply, or the simulation's next reach
      ▼
    Live.publish (after the answer, outside every lock) → fanout → dashboards, 3D scene, …

The commit is the acknowledgement: a crash loses no acknowledged reach, and any process can
take the next one. Exactly once: a reach for an index already stored is answered again from
storage and writes nothing; one ahead of the next expected is refused
(`IterationOutOfOrder`).

A reach that ends its session as planned (or for too many failed reaches) answers right
after its commit, as any reach does: its end, and the end's event, are built before the
writer's turn from what the reach read and computed, and committed with it (no second turn,
no read back). Every other committed change of a session (a lifecycle step, a device coming
or going, a reach that paused it or ended it as confident) is told by `changed`, after its
commit. Across processes an event is announced through the database (`storage.notify`): the
reach's (and its end's) inside its own transaction, a change right after its commit, so a
session's events arrive everywhere in the order they were committed. When a session ends,
everything this process kept for it is dropped (`offer`: the live path subscribes to its own
events).
"""

import contextlib
import dataclasses
import threading
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

import storage
from backend.live import events, lifecycle, results, step, task_sources
from backend.live.fanout import Event, Fanout
from backend.live.gate import WriteGate
from backend.live.presence import Presence
from backend.live.warm import Warm
from backend.schemas import ReachAnswer, ReachIn, SessionOut, SignatureOut
from personalizer import task, verdict
from storage import EndReason, FittingSession, LiveSession, SessionState

WAITING_STATES = (SessionState.created, SessionState.paused)
"""A connected session's device waits in these, asking again every second or two."""
ENDS_WITH_ITS_REACH = (EndReason.planned, EndReason.too_many_failed_reaches)
"""A reach that ends its session for these stores the end in its own transaction (one
commit, shared with the reaches queued beside it, where an end of its own took the writer's
turn for another), and is answered once it is committed; a pause, or an end once the verdict
over the stored reaches is confident, follows the reach's commit."""


@dataclasses.dataclass(frozen=True)
class Recorded:
    """What one reach came to: the device's answer, and the committed events to publish."""

    answer: ReachAnswer
    events: tuple[Event, ...] = ()
    """Empty for a repeat of a stored reach: nothing new happened."""


@dataclasses.dataclass(frozen=True, slots=True)
class _Stepped:
    """A reach stepped, not yet stored: what it comes to, its event, its write, and what is
    kept warm once it is stored (the personalizer's state text and object, the task's)."""

    outcome: step.Outcome
    event: Event
    recording: storage.Recording
    kept: tuple[str, Any, tuple[str, Any] | None]
    ended: Event | None
    """The session's end, when the reach ends it with its own commit."""


def stored_answer(db: storage.Raw, session: LiveSession, index: int) -> ReachAnswer:
    """The answer that acknowledged reach `index` when it was recorded."""
    following = storage.theta_of(db, session.id, index + 1)
    theta = following if following is not None else session.theta
    theta = task.SafeRange.of(session).clamp(theta)
    return ReachAnswer(iteration=index + 1, theta=theta, state=session.state)


class Live:
    def __init__(
        self,
        open_db: sessionmaker[Session],
        fanout: Fanout,
        presence: Presence,
    ) -> None:
        self._open_db = open_db
        self._engine = open_db.kw["bind"]
        self.fanout = fanout
        self.presence = presence
        self.gate = WriteGate(
            sqlite=self._engine.dialect.name == "sqlite",
            own_connection=lambda: storage.checked_out(self._engine),
            announcing=fanout.cross_process,
        )
        self.warm = Warm()
        fanout.subscribe(self)
        self._silence: dict[int, threading.Timer] = {}  # REST devices, until they fall silent
        self._silence_lock = threading.Lock()
        self._stopped = False

    def record(
        self,
        session_id: int,
        reach: ReachIn | None = None,
        authorize: Callable[[LiveSession | None], None] | None = None,
    ) -> Recorded:
        """Record one reach (blocking: call from a worker thread). `reach` None: a simulated
        session's next reach, made by its task. `authorize` checks the caller (raising to
        refuse) against the session as read (None: there is none), before anything else.

        Raises `storage.WrongState` unless running (a simulated session included),
        `storage.IterationOutOfOrder` for a future index, `storage.NotFound`.
        """
        with self.gate.session(session_id):
            with storage.connect(self._engine) as raw:
                stepped = self._step(raw, session_id, reach, authorize)
                if isinstance(stepped, Recorded):
                    return stepped
                if not self.gate.writes_on_its_own:  # written on this connection
                    done = self._store(raw, stepped)
            if self.gate.writes_on_its_own:  # the connection is back before the writer's turn
                done = self._store(None, stepped)
            if isinstance(done, Recorded):
                return done
            outcome, event = done
            with self._open_db() as db:
                changed = self._follow(db, outcome)
                if changed is None:
                    return Recorded(outcome.answer, (event,))
                return Recorded(step.answer(changed), (event, self._announced(db, changed)))

    def _step(
        self,
        raw: storage.Raw,
        session_id: int,
        reach: ReachIn | None,
        authorize: Callable[[LiveSession | None], None] | None,
    ) -> Recorded | _Stepped:
        """`record` up to the write, on a pooled connection of its own (no ORM Session): the
        stored answer of a repeated reach, or the reach stepped, ready to store."""
        try:
            session = storage.read_session(raw, session_id)
        except storage.NotFound:
            if authorize is not None:
                authorize(None)  # a caller is refused alike, whether or not it exists
            raise
        if authorize is not None:
            authorize(session)
        person = None
        if reach is None:
            if session.state != SessionState.running:
                raise storage.WrongState(session_id, session.state, "take a simulated reach")
            person = self.warm.task(session)
            reach = task_sources.simulated_reach(person, session.theta, session.next_iteration)
        if reach.iteration < session.next_iteration:
            return Recorded(stored_answer(raw, session, reach.iteration))
        p = self.warm.personalizer(session)
        outcome = step.step_reach(session, p, reach)
        connected = session_id in self.presence
        event = events.iteration_event(outcome.row, outcome.session, device_connected=connected)
        task_state = None if person is None else step.encode(person.state)
        ending = ended = None
        if outcome.ending in ENDS_WITH_ITS_REACH:
            scored = storage.scored_columns(raw, session_id)
            session_ended, ending = lifecycle.ending_with(
                outcome.session, outcome.ending, outcome.row, scored
            )
            ended = events.undecided_event(session_ended, device_connected=connected)
            if self.fanout.cross_process:
                ending = dataclasses.replace(ending, announce=events.announcement(ended))
        recording = storage.Recording(
            outcome.row,
            next_theta=outcome.session.theta,
            personalizer_state=outcome.personalizer_state,
            task_state=task_state,
            announce=(events.announcement(event) if self.fanout.cross_process else None),
            ending=ending,
        )
        kept = (outcome.personalizer_state, p, None if person is None else (task_state, person))
        return _Stepped(outcome, event, recording, kept, ended)

    def _store(
        self, raw: storage.Raw | None, stepped: _Stepped
    ) -> Recorded | tuple[step.Outcome, Event]:
        """Write the reach through the gate (on `raw`, or the gate's own connection): what it
        comes to, or the stored outcome whose end, pause or confidence is still to see."""
        outcome = stepped.outcome
        try:
            self.gate.record(raw, stepped.recording)
        except storage.DuplicateIteration:  # another writer got there first: as it did
            with contextlib.ExitStack() as stack:
                raw = raw or stack.enter_context(storage.connect(self._engine))
                again = storage.read_session(raw, outcome.session.id)
                return Recorded(stored_answer(raw, again, outcome.row["index"]))
        self.warm.keep(outcome.session.id, *stepped.kept)
        if stepped.ended is not None:  # committed with the reach: nothing follows
            return Recorded(outcome.answer, (stepped.event, stepped.ended))
        if outcome.ending is None and not outcome.may_be_confident:
            return Recorded(outcome.answer, (stepped.event,))
        return outcome, stepped.event

    def _follow(self, db: Session, outcome: step.Outcome) -> FittingSession | None:
        """End or pause the session as the reach just stored says; the changed session
        (committed), or None."""
        session, writer = outcome.session, self.gate.writer
        if outcome.ending == step.PAUSE:
            return lifecycle.pause_for_failures(db, session, writer)
        if outcome.ending is not None:
            return lifecycle.end_after_reach(db, session, outcome.ending, writer)
        if outcome.may_be_confident:
            scored = results.scored_rows(db, session.id)
            probe = results.probe_amplitude(session)
            bounds = {"theta_min": session.theta_min, "theta_max": session.theta_max}
            if verdict.stop_now(*scored, probe_amplitude=probe, **bounds):
                return lifecycle.end_after_reach(db, session, EndReason.confident, writer)
        return None

    def publish(self, recorded: Recorded) -> None:
        """After the answer: the committed events to every subscriber (any thread)."""
        self.fanout.committed(*recorded.events)

    def session_out(self, db: Session, session: FittingSession) -> SessionOut:
        """The API's view of a session, with what only this process knows (its devices)."""
        accepted = storage.accepted_theta_of(db, session) if session.accepted else None
        decision = decision_of(db, session) if session.accepted is not None else {}
        if superseded := storage.superseded_by(db, session):
            decision["superseded_by"] = superseded
        return SessionOut.from_row(
            session,
            accepted_theta=accepted,
            device_connected=session.id in self.presence,
            **decision,
        )

    def changed(self, db: Session, session: FittingSession) -> None:
        """A committed change of `session`: tell its watchers, in every process (blocking)."""
        self.fanout.committed(self._announced(db, session))

    def _announced(self, db: Session, session: FittingSession) -> Event:
        event = events.session_event(self.session_out(db, session))
        storage.announce(db, events.announcement(event))
        db.commit()
        return event

    def offer(self, event: Event) -> bool:
        """The live path's own subscription (`fanout.Subscriber`): when a session ends, in
        this process or another, what this process kept for it (its turn, its warm state)
        is dropped."""
        if event.ended:
            self.gate.forget(event.session_id)
            self.warm.drop(event.session_id)
        return True

    def device_connected(self, session_id: int) -> None:
        """A device opened a task socket: its watchers hear if it was not present (blocking)."""
        present = session_id in self.presence
        self.presence.connected(session_id, +1)
        if not present:
            self._tell(session_id)

    def device_left(self, session_id: int, heard: SessionState) -> None:
        """A task socket closed, its device having last heard the session `heard` (blocking).
        A device waiting for Start or Resume closes to ask again a moment later: it was seen
        now, and its watchers hear it gone only once it has been silent for
        `presence.REST_SEEN_S`. Otherwise they hear at once."""
        waiting = heard in WAITING_STATES
        if waiting:
            self.presence.polled(session_id)
        self.presence.connected(session_id, -1)
        if waiting:
            self._until_silent(session_id)
        else:
            self._tell(session_id)

    def device_polled(self, session_id: int) -> None:
        """The session's REST device made a request: its watchers hear when it appears, and
        again once it has been silent for `presence.REST_SEEN_S` (blocking)."""
        if self.presence.polled(session_id):
            self._tell(session_id)
            self._until_silent(session_id)

    def _until_silent(self, session_id: int) -> None:
        left = self.presence.silent_in(session_id)
        with self._silence_lock:
            self._silence.pop(session_id, None)
            if left > 0 and not self._stopped:
                timer = threading.Timer(left, self._until_silent, (session_id,))
                timer.daemon = True
                self._silence[session_id] = timer
                timer.start()
                return
        self._tell(session_id)

    def _tell(self, session_id: int) -> None:
        """A device came or went: the session as it is now, to its watchers. While nothing is
        decided on its result (always, while its device reaches) from one raw read, not the
        ORM's: a clinic's devices come and go together, at its sessions' starts and ends."""
        with storage.connect(self._engine) as raw:
            session = storage.read_session(raw, session_id)
            if session.accepted is None:
                connected = session_id in self.presence
                event = events.undecided_event(session, device_connected=connected)
                if self.fanout.cross_process:
                    storage.announce(raw, events.announcement(event))
                self.fanout.committed(event)
                return
        with self._open_db() as db:
            self.changed(db, storage.get_session(db, session_id))

    def read(self, session_id: int) -> LiveSession | None:
        """The session as a reach reads it (one raw statement); None when there is none."""
        with storage.connect(self._engine) as raw:
            try:
                return storage.read_session(raw, session_id)
            except storage.NotFound:
                return None

    def stop(self) -> None:
        """Stop watching REST devices fall silent, and give the writer's connection back (at
        shutdown)."""
        with self._silence_lock:
            self._stopped = True
            for timer in self._silence.values():
                timer.cancel()
        self.gate.close()

    def fail(self, session_id: int, failure: str) -> None:
        """A simulated session whose task broke: failed, and said so (blocking)."""
        with self._open_db() as db:
            with self.gate.writer:
                session = storage.fail_session(db, session_id, failure)
                db.commit()
            self.changed(db, session)


def decision_of(db: Session, session: FittingSession) -> dict[str, object]:
    """A decided session's signatures (each with its signer's name) and revocation."""
    signatures = [
        SignatureOut.model_validate(
            {c: getattr(s, c) for c in SignatureOut.model_fields if hasattr(s, c)}
            | {"signed_by": storage.get_clinician(db, s.clinician_id).display_name}
        )
        for s in storage.signatures_of(db, session.id)
    ]
    revoked = next((s.at for s in signatures if s.action == storage.Signed.revoke), None)
    return {"signatures": signatures, "revoked_at": revoked}
