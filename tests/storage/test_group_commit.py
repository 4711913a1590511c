"""Group commit: reaches of several sessions stored in one transaction, each
refused or stored on its own; on SQLite the write gate commits the queued reaches together."""

import dataclasses
import json
import math
import threading
import time

import pytest
from sqlalchemy import event, select
from sqlalchemy.exc import IntegrityError

import storage
from backend.live.gate import WriteGate
from storage import DuplicateIteration, IterationOutOfOrder, WrongState
from storage.types import utcnow


def recording(row) -> storage.Recording:
    return storage.Recording(
        row,
        next_theta=1.0 + row["index"] / 100,
        personalizer_state=json.dumps({"step": row["index"]}),
    )


def commits(engine) -> list[int]:
    """A list that grows by one at every commit on `engine`."""
    seen: list[int] = []
    event.listen(engine, "commit", lambda connection: seen.append(1))
    return seen


@pytest.fixture
def running(db, new_session, clinician):
    """make(n): n running sessions, one per patient (a patient has one live session)."""

    def make(n: int) -> list[int]:
        ids = []
        for k in range(n):
            patient = storage.create_patient(db, f"GC-{k}", clinician.id)
            db.flush()
            session = new_session(patient.id)
            storage.start_session(db, session.id)
            ids.append(session.id)
        db.commit()
        return ids

    return make


def test_a_batch_stores_each_good_reach_and_refuses_each_bad_one_alone(
    engine, db, running, new_session, reach
):
    a, b = running(2)
    idle = new_session().id  # created, never started
    storage.record_iteration(db, recording(reach(b, 1)))
    seen = commits(engine)
    refusals = storage.record_iterations(
        db,
        [
            recording(reach(a, 1)),
            recording(reach(b, 1)),  # stored before: a duplicate
            recording(reach(b, 3)),  # b expects 2
            recording(reach(idle, 1)),
            recording(reach(a, 2, score=math.inf)),
            recording(reach(b, 2)),
        ],
    )
    assert len(seen) == 1
    kinds = [type(r) if r is not None else None for r in refusals]
    assert kinds == [None, DuplicateIteration, IterationOutOfOrder, WrongState, ValueError, None]
    db.expunge_all()
    assert [i.index for i in storage.list_iterations(db, a)] == [1]
    assert [i.index for i in storage.list_iterations(db, b)] == [1, 2]
    assert storage.list_iterations(db, idle) == []
    assert (storage.get_session(db, a).next_iteration, storage.get_session(db, b).theta) == (
        2,
        1.02,
    )


class CountedTurns:
    """A writer's lock that counts the turns taken."""

    def __init__(self, lock) -> None:
        self.lock, self.taken = lock, 0

    def __enter__(self) -> None:
        self.lock.acquire()
        self.taken += 1

    def __exit__(self, *exc) -> None:
        self.lock.release()


def test_reaches_queued_for_the_writer_share_one_commit_and_one_turn(engine, db, running, reach):
    """On SQLite, and on PostgreSQL where each reach is announced (its commit holds the
    database's notification lock until its fsync is done). A reach written in another's turn
    is answered without taking the writer's turn itself (where it would wait behind the next
    batch's fsync)."""
    sessions = running(8)
    gate = WriteGate(sqlite=engine.dialect.name == "sqlite", announcing=True)
    gate.writer = turns = CountedTurns(gate.writer)
    make = storage.make_sessionmaker(engine)
    done: list[int] = []

    def device(session_id: int) -> None:
        with make() as own:
            gate.record(own, recording(reach(session_id, 1)))
        done.append(session_id)

    seen = commits(engine)
    threads = [threading.Thread(target=device, args=(s,)) for s in sessions]
    with gate.writer:  # another writer's turn: all eight queue behind it
        for thread in threads:
            thread.start()
        deadline = time.monotonic() + 10
        while gate.waiting < len(sessions) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert gate.waiting == len(sessions) and done == []  # nobody answered before a commit
    for thread in threads:
        thread.join(10)
    assert sorted(done) == sorted(sessions) and len(seen) == 1
    assert turns.taken == 2  # the test's own, and the one that wrote all eight
    db.expunge_all()
    assert all([i.index for i in storage.list_iterations(db, s)] == [1] for s in sessions)


def test_a_reach_that_ends_its_session_stores_the_end_in_its_own_transaction_or_nothing(
    engine, db, running, reach
):
    a, b = running(2)
    patient = {s: storage.get_session(db, s).patient_id for s in (a, b)}

    def ending(session_id: int) -> storage.Ending:
        result = {"theta": 1.2, "verdict": "converged"}
        return storage.Ending(
            storage.SessionState.finished,
            storage.EndReason.planned,
            json.dumps(result),
            patient[session_id],
            "finish",
            json.dumps({"end_reason": "planned", **result}),
            utcnow(),
        )

    last = [
        dataclasses.replace(recording(reach(a, 1)), ending=ending(a)),
        dataclasses.replace(recording(reach(b, 2)), ending=ending(b)),  # b expects 1: refused
    ]
    seen = commits(engine)
    refusals = storage.record_iterations(db, last)
    assert len(seen) == 1 and refusals[0] is None and isinstance(refusals[1], IterationOutOfOrder)
    db.expunge_all()
    ended, untouched = storage.get_session(db, a), storage.get_session(db, b)
    assert (ended.state, ended.end_reason, ended.next_iteration) == ("finished", "planned", 2)
    assert ended.result == {"theta": 1.2, "verdict": "converged"} and ended.ended_at is not None
    assert (untouched.state, untouched.result, untouched.ended_at) == ("running", None, None)
    entries = [(e.action, e.session_id, e.detail) for e in storage.audit_log(db)]
    assert ("finish", a, {"end_reason": "planned", "theta": 1.2, "verdict": "converged"}) in entries
    assert [e for e in entries if e[0] == "finish" and e[1] == b] == []


def test_on_a_pooled_connection_of_its_own_reaches_are_stored_and_refused_alike(
    engine, db, running, reach
):
    (a,) = running(1)
    with storage.connect(engine) as raw:
        storage.record_iteration(raw, recording(reach(a, 1)))
        with pytest.raises(DuplicateIteration):
            storage.record_iteration(raw, recording(reach(a, 1)))
        with pytest.raises(IterationOutOfOrder):
            storage.record_iteration(raw, recording(reach(a, 3)))
        storage.record_iteration(raw, recording(reach(a, 2)))
    db.expunge_all()
    assert [i.index for i in storage.list_iterations(db, a)] == [1, 2]
    assert storage.get_session(db, a).next_iteration == 3


def test_on_a_pooled_connection_a_reach_whose_end_cannot_be_stored_is_not_stored_either(
    engine, db, running, reach
):
    (a,) = running(1)
    unwritable = storage.Ending(
        storage.SessionState.finished,
        storage.EndReason.planned,
        json.dumps({"theta": 1.2}),
        storage.get_session(db, a).patient_id,
        None,  # the audit entry's action is NOT NULL: its INSERT fails, after the reach's
        json.dumps({"end_reason": "planned"}),
        utcnow(),
    )
    with storage.connect(engine) as raw:
        with pytest.raises(IntegrityError):
            storage.record_iteration(
                raw, dataclasses.replace(recording(reach(a, 1)), ending=unwritable)
            )
        storage.record_iteration(raw, recording(reach(a, 1)))  # the connection still works
    db.expunge_all()
    assert [i.index for i in storage.list_iterations(db, a)] == [1]
    assert storage.get_session(db, a).state == "running"


def test_a_pooled_connection_goes_back_to_the_pool_as_the_others_are(database_url, running):
    (a,) = running(1)
    alone = storage.make_engine(database_url, pool_size=1, max_overflow=0)
    try:
        with storage.connect(alone) as raw:
            storage.read_session(raw, a)
        with storage.make_sessionmaker(alone)() as session:  # the same connection again
            storage.create_clinic(session, "Rolled back")
            session.flush()
            session.rollback()  # undone: it is not left committing each statement
        with storage.make_sessionmaker(alone)() as session:
            named = select(storage.Clinic).where(storage.Clinic.name == "Rolled back")
            assert session.scalars(named).all() == []
    finally:
        alone.dispose()
