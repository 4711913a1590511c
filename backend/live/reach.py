"""The live path of one reach, top to bottom.

1. `Live.record` (in a worker thread, never on the event loop): in the session's turn
   (`WriteGate`), one read of the session row; for a simulated session the task makes its
   next reach from the stored task state; `fitting.apply_reach` updates the personalizer and
   commits the iteration with the session's new state, the commit being the
   acknowledgement. Out comes a `fitting.Recorded`: the answer and the committed events,
   serialised once, inside the transaction.
2. The caller answers at once: the device's WebSocket sends the answer, a REST reach returns
   it, a simulated session takes its next reach from it.
3. Only then `Live.publish` hands the events to the fan-out, outside every lock: dashboards,
   the 3D scene and any other subscriber, each behind its own bounded queue (`fanout`).

Every other committed change of a session (a lifecycle step, a hold, a decision, a device
coming or going, a reach that ended or paused it) is told by `changed`, after its commit.
Across processes an event is announced through the database (`storage.notify`): the reach's
inside its own transaction, a change right after its commit, so a session's events arrive
everywhere in the order they were committed.
"""

import dataclasses
import json
import threading
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

import storage
from backend.live import events, fitting, task_sources
from backend.live.fanout import Event, Fanout
from backend.live.gate import WriteGate
from backend.live.presence import Presence
from backend.schemas import ReachIn, SessionOut, SignatureOut
from storage import FittingSession, SessionState


class Live:
    def __init__(
        self,
        sessions: sessionmaker[Session],
        fanout: Fanout,
        presence: Presence,
    ) -> None:
        self._sessions = sessions
        self.fanout = fanout
        self.presence = presence
        self.gate = WriteGate(sqlite=sessions.kw["bind"].dialect.name == "sqlite")
        self.warm = fitting.WarmPersonalizers()
        self._silence: dict[int, threading.Timer] = {}  # REST devices, until they fall silent
        self._silence_lock = threading.Lock()
        self._stopped = False

    def record(
        self,
        session_id: int,
        reach: ReachIn | None = None,
        authorize: Callable[[Session], None] | None = None,
    ) -> fitting.Recorded:
        """Record one reach (blocking: call from a worker thread). `reach` None: a simulated
        session's next reach, made from its stored task state. `authorize` checks the caller
        (raising to refuse) in the reach's own database session, before anything is read.

        Raises `storage.WrongState` unless running (a simulated session included),
        `storage.IterationOutOfOrder` for a future index, `storage.NotFound`.
        """
        with self.gate.session(session_id), self._sessions() as db:
            if authorize is not None:
                authorize(db)
            session = storage.read_session(db, session_id)
            task_state = None
            if reach is None:
                if session.state != SessionState.running:
                    raise storage.WrongState(session_id, session.state, "take a simulated reach")
                reach, task_state = task_sources.simulated_reach(
                    session.task_kind,
                    json.loads(session.task_state),
                    session.theta,
                    session.next_iteration,
                )
            recorded = fitting.apply_reach(
                db,
                session,
                reach,
                task_state,
                gate=self.gate,
                warm=self.warm,
                device_connected=session_id in self.presence,
            )
            if recorded.changed is None:
                return recorded
            event = self._announced(db, recorded.changed)
        return dataclasses.replace(recorded, events=(*recorded.events, event))

    def publish(self, recorded: fitting.Recorded) -> None:
        """After the answer: the committed events to every subscriber (any thread)."""
        self.fanout.committed(*recorded.events)

    def session_out(self, db: Session, session: FittingSession) -> SessionOut:
        """The API's view of a session, with what only this process knows (its devices)."""
        accepted = storage.accepted_theta_of(db, session) if session.accepted else None
        decision = decision_of(db, session) if session.accepted is not None else {}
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

    def device_connected(self, session_id: int, change: int) -> None:
        """A device connected (+1) or went away (−1): tell the session's watchers (blocking)."""
        self.presence.connected(session_id, change)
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
        with self._sessions() as db:
            self.changed(db, storage.get_session(db, session_id))

    def stop(self) -> None:
        """Stop watching REST devices fall silent (at shutdown)."""
        with self._silence_lock:
            self._stopped = True
            for timer in self._silence.values():
                timer.cancel()

    def fail(self, session_id: int, failure: str) -> None:
        """A simulated session whose task broke: failed, and said so (blocking)."""
        with self._sessions() as db:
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
