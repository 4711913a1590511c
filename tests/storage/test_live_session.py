"""`read_session`: the live path's one frozen value, read on the raw connection, is what the
ORM reads, and counts the failed reaches it ends with."""

import dataclasses
import json

import storage
from storage import EndReason, SessionState, TaskKind


def test_the_raw_read_is_the_orm_read(db, running_session, reach):
    storage.hold_theta(db, running_session.id, 1.4)
    db.commit()
    for index in (1, 2, 3):
        storage.record_iteration(
            db,
            storage.Recording(
                reach(running_session.id, index, discarded=index > 1, trajectory={"t": [0, 1]}),
                next_theta=1.2,
                personalizer_state=json.dumps({"kind": "greybox", "step": index}),
                task_state=json.dumps({"x": [index]}),
            ),
        )
    live = storage.read_session(db, running_session.id)
    db.expunge_all()
    orm = storage.get_session(db, running_session.id)
    for field in dataclasses.fields(live):
        if field.name in ("personalizer_state", "task_state"):
            assert json.loads(getattr(live, field.name)) == getattr(orm, field.name)
        elif field.name != "failed_in_a_row":
            assert getattr(live, field.name) == getattr(orm, field.name), field.name
    assert live.failed_in_a_row == 2 and live.next_iteration == 4
    assert live.state is SessionState.running and live.task_kind is TaskKind.simulated
    assert live.started_at.tzinfo is not None and live.held_theta == 1.4
    stored = storage.list_iterations(db, running_session.id)
    assert stored[0].trajectory == {"t": [0, 1]} and stored[0].received_at.tzinfo is not None
    assert [row.discarded for row in stored] == [False, True, True]


def test_an_ended_session_reads_with_its_result(db, running_session):
    storage.stop_session(db, running_session.id, end_reason=EndReason.stopped, result={"theta": 1})
    db.commit()
    live = storage.read_session(db, running_session.id)
    assert live.state is SessionState.stopped and live.end_reason is EndReason.stopped
    assert live.result == {"theta": 1} and live.ended_at is not None and live.accepted is None
    assert live.failed_in_a_row == 0
