"""Recording iterations: one transaction with the session's state; refusals store nothing."""

import json
import math

import pytest
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

import storage
from storage import DuplicateIteration, Iteration, IterationOutOfOrder, WrongState


def record(db, row, next_theta, personalizer_state=None):
    """`storage.record_iteration` with made-up states that name the reach."""
    i = row["index"]
    storage.record_iteration(
        db,
        storage.Recording(
            row,
            next_theta=next_theta,
            personalizer_state=json.dumps(personalizer_state or {"kind": "greybox", "step": i}),
            task_state=json.dumps({"x": [i, -i]}),
        ),
    )


def stored(db, session_id):
    return [(i.index, i.score) for i in storage.list_iterations(db, session_id)]


def test_record_iteration_moves_the_session_on_in_the_same_commit(db, running_session, reach):
    record(db, reach(running_session.id, 1), next_theta=1.25)
    db.expunge_all()  # read back what the database holds, not the objects in memory
    session = storage.get_session(db, running_session.id)
    assert (session.next_iteration, session.theta, session.theta_hat) == (2, 1.25, 1.0005)
    assert session.personalizer_state == {"kind": "greybox", "step": 1}
    assert session.task_state == {"x": [1, -1]}
    row = storage.get_iteration(db, running_session.id, 1)
    assert row is not None and row.received_at.tzinfo is not None
    assert (row.theta, row.score, row.mode, row.discarded) == (1.001, 101.0, "gradient", False)


def test_a_second_write_of_the_same_index_is_refused_and_stores_nothing(db, running_session, reach):
    record(db, reach(running_session.id, 1), next_theta=1.1)
    with pytest.raises(DuplicateIteration) as refused:
        record(db, reach(running_session.id, 1, score=5.0), next_theta=2.0)
    assert (refused.value.session_id, refused.value.index) == (running_session.id, 1)
    db.expunge_all()
    assert stored(db, running_session.id) == [(1, 101.0)]
    session = storage.get_session(db, running_session.id)
    assert (session.next_iteration, session.theta) == (2, 1.1)


def test_a_writer_with_a_stale_view_is_refused_by_the_database_state(
    engine, db, running_session, reach
):
    with storage.make_sessionmaker(engine)() as other:
        stale = storage.get_session(other, running_session.id)
        assert stale.next_iteration == 1
        record(db, reach(running_session.id, 1), next_theta=1.1)
        with pytest.raises(DuplicateIteration):
            record(other, reach(running_session.id, 1), next_theta=1.2)
    assert stored(db, running_session.id) == [(1, 101.0)]


def test_the_database_itself_refuses_a_duplicate_index(db, running_session, reach):
    db.add(Iteration(**reach(running_session.id, 1)))
    db.commit()
    db.add(Iteration(**reach(running_session.id, 1)))
    with pytest.raises(IntegrityError):
        db.commit()
    db.rollback()
    assert db.scalar(select(func.count()).select_from(Iteration)) == 1


def test_an_index_ahead_of_the_next_expected_is_refused(db, running_session, reach):
    with pytest.raises(IterationOutOfOrder) as refused:
        record(db, reach(running_session.id, 2), next_theta=1.1)
    assert refused.value.expected == 1
    assert stored(db, running_session.id) == []


def test_an_unknown_session_is_not_found(db, reach):
    with pytest.raises(storage.NotFound):
        record(db, reach(999, 1), next_theta=1.1)


@pytest.mark.parametrize("state", ["created", "paused", "stopped"])
def test_only_a_running_session_records_iterations(db, new_session, reach, state):
    session = new_session()
    if state != "created":
        storage.start_session(db, session.id)
        {"paused": storage.pause_session, "stopped": storage.stop_session}[state](db, session.id)
    db.commit()
    with pytest.raises(WrongState):
        record(db, reach(session.id, 1), next_theta=1.1)
    assert stored(db, session.id) == []


def test_a_resent_reach_after_the_session_ended_is_still_a_duplicate(db, running_session, reach):
    record(db, reach(running_session.id, 1), next_theta=1.1)
    storage.stop_session(db, running_session.id)
    db.commit()
    with pytest.raises(DuplicateIteration):
        record(db, reach(running_session.id, 1), next_theta=1.1)


@pytest.mark.parametrize("field", ["score", "theta", "reach_time_s"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_numbers_are_refused(db, running_session, reach, field, value):
    with pytest.raises(ValueError, match=field):
        record(db, reach(running_session.id, 1, **{field: value}), next_theta=1)
    assert stored(db, running_session.id) == []


def test_a_discarded_reach_is_stored_without_a_score_and_keeps_the_state(
    db, running_session, reach
):
    record(db, reach(running_session.id, 1), next_theta=1.1)
    discarded = reach(
        running_session.id,
        2,
        score=None,
        reach_time_s=3.4,
        discarded=True,
        filtered_score=None,
        gradient=None,
        curvature=None,
        mode=None,
    )
    record(db, discarded, next_theta=1.1, personalizer_state={"kind": "greybox", "step": 1})
    db.expunge_all()
    assert stored(db, running_session.id) == [(1, 101.0), (2, None)]
    assert storage.get_session(db, running_session.id).next_iteration == 3


def test_a_missing_score_on_a_kept_reach_is_refused_by_the_database(db, running_session, reach):
    session_id = running_session.id
    with pytest.raises(IntegrityError):
        record(db, reach(session_id, 1, score=None), next_theta=1.1)
    db.expunge_all()
    assert stored(db, session_id) == []
    assert storage.get_session(db, session_id).next_iteration == 1


def test_record_iteration_refuses_to_commit_someone_elses_pending_changes(
    db, running_session, reach
):
    running_session.failure = "pending"
    with pytest.raises(ValueError, match="pending"):
        record(db, reach(running_session.id, 1), next_theta=1.1)
