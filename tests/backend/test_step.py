"""`step_reach`: one reach as a value, on seeded inputs, without a database."""

import dataclasses
import itertools
import json
import random
from datetime import UTC, datetime

import pytest

import personalizer
from backend.live import step
from backend.live.lifecycle import FAILED_IN_A_ROW
from backend.schemas import ReachIn
from personalizer import SUBJECTS, GreyBoxPatient
from personalizer.task import MAX_STEP, THETA_MAX, THETA_MIN
from storage import EndReason, LiveSession, SessionState, TaskKind


def live_session(p: personalizer.base.Personalizer, **changes) -> LiveSession:
    session = LiveSession(
        id=7,
        patient_id=3,
        clinician_id=1,
        task_kind=TaskKind.connected,
        tuning="bayes-quadratic",
        personalizer_settings=dataclasses.asdict(p.settings),
        seed=None,
        subject=None,
        speed=None,
        start_theta=p.theta,
        theta_min=THETA_MIN,
        theta_max=THETA_MAX,
        max_step=MAX_STEP,
        planned_iterations=30,
        state=SessionState.running,
        failure=None,
        created_at=datetime(2026, 1, 5, 9, 0, tzinfo=UTC),
        started_at=datetime(2026, 1, 5, 9, 1, tzinfo=UTC),
        ended_at=None,
        next_iteration=1,
        theta=p.theta,
        theta_hat=p.theta_hat,
        personalizer_state=step.encode(p.changing_state),
        task_state=None,
        stop_when_confident=False,
        prior_session_id=None,
        held_theta=None,
        pause_reason=None,
        result=None,
        end_reason=None,
        accepted=None,
        archived_at=None,
        device_token_hash=None,
        failed_in_a_row=0,
    )
    return dataclasses.replace(session, **changes)


def reaches(seed: int, n: int, start: int = 1) -> list[ReachIn]:
    rng = random.Random(seed)
    return [
        ReachIn(iteration=i, end_error_cm=rng.uniform(0.5, 6), reach_time_s=rng.uniform(0.7, 2))
        for i in range(start, start + n)
    ]


def run(session: LiveSession, p, messages: list[ReachIn]) -> list[step.Outcome]:
    outcomes = []
    for reach in messages:
        outcome = step.step_reach(session, p, reach)
        outcomes.append(outcome)
        session = dataclasses.replace(
            outcome.session, personalizer_state=outcome.personalizer_state
        )
    return outcomes


def test_a_scored_reach_gives_the_row_the_next_session_and_the_answer():
    p = personalizer.create()
    session = live_session(p)
    (reach,) = reaches(1, 1)
    outcome = step.step_reach(session, p, reach)
    row = outcome.row
    assert row["index"] == 1 and row["theta"] == session.theta and not row["discarded"]
    assert row["score"] == pytest.approx(personalizer.score(reach.end_error_cm, reach.reach_time_s))
    assert row["theta_hat"] == p.theta_hat and row["mode"] == p.last.mode
    assert outcome.session.next_iteration == 2 and outcome.session.theta == p.theta
    assert json.loads(outcome.personalizer_state) == p.changing_state
    assert outcome.answer.iteration == 2 and outcome.answer.theta == p.theta
    assert outcome.answer.state == SessionState.running and outcome.ending is None
    assert session.next_iteration == 1  # the value read is left as it was


def test_the_same_inputs_give_the_same_outcomes():
    first = run(live_session(personalizer.create()), personalizer.create(), reaches(5, 12))
    again = run(live_session(personalizer.create()), personalizer.create(), reaches(5, 12))
    strip = [{k: v for k, v in o.row.items() if k != "received_at"} for o in first]
    assert strip == [{k: v for k, v in o.row.items() if k != "received_at"} for o in again]
    assert [o.answer for o in first] == [o.answer for o in again]


def test_a_failed_reach_is_repeated_at_the_same_theta_and_not_learnt():
    p = personalizer.create()
    session = live_session(p, next_iteration=5, failed_in_a_row=2)
    before = p.changing_state
    failed = ReachIn(iteration=5, end_error_cm=2.0, reach_time_s=3.4)
    outcome = step.step_reach(session, p, failed)
    assert outcome.row["discarded"] and outcome.row["score"] is None
    assert p.changing_state == before and outcome.session.theta == session.theta
    assert outcome.session.failed_in_a_row == 3 and outcome.ending is None


def test_failed_reaches_in_a_row_pause_the_session():
    p = personalizer.create()
    session = live_session(p, next_iteration=12, failed_in_a_row=FAILED_IN_A_ROW - 1)
    outcome = step.step_reach(session, p, ReachIn(iteration=12, discarded=True))
    assert outcome.ending == step.PAUSE and outcome.answer.state == SessionState.paused


def test_as_many_failed_reaches_as_planned_ones_stop_the_session():
    p = personalizer.create()
    session = live_session(p, planned_iterations=3, next_iteration=3, failed_in_a_row=2)
    outcome = step.step_reach(session, p, ReachIn(iteration=3, discarded=True))
    assert outcome.ending == EndReason.too_many_failed_reaches
    assert outcome.answer.state == SessionState.stopped


def test_the_last_planned_reach_finishes_the_session():
    p = personalizer.create()
    outcomes = run(live_session(p, planned_iterations=4), p, reaches(2, 4))
    assert [o.ending for o in outcomes] == [None, None, None, EndReason.planned]
    assert outcomes[-1].answer.state == SessionState.finished


def test_a_held_theta_is_approached_at_most_the_session_step_a_reach():
    p = personalizer.create()
    session = live_session(p, held_theta=2.2, max_step=0.08)
    thetas = [session.theta]
    for reach in reaches(3, 6):
        outcome = step.step_reach(session, p, reach)
        session = outcome.session
        thetas.append(session.theta)
    steps = [b - a for a, b in itertools.pairwise(thetas)]
    assert all(0 < s <= 0.08 + 1e-12 for s in steps)
    assert thetas[-1] == pytest.approx(thetas[0] + 6 * 0.08)


def test_theta_stays_in_the_session_range():
    p = personalizer.create(safe_range=personalizer.task.SafeRange(0.9, 1.2, 0.1))
    session = live_session(p, theta_min=0.9, theta_max=1.2, held_theta=1.2)
    for reach in reaches(6, 8):
        session = step.step_reach(session, p, reach).session
        assert 0.9 <= session.theta <= 1.2
    assert session.theta == 1.2


def closed_loop(session: LiveSession, p, n: int) -> list[step.Outcome]:
    """`n` reaches of a simulated grey-box person (seeded) at the θ each answer gives."""
    person = GreyBoxPatient(SUBJECTS["A"], seed=11)
    outcomes = []
    for _ in range(n):
        score = float(person.reach(session.theta))
        outcome = step.step_reach(
            session, p, ReachIn(iteration=session.next_iteration, score=score)
        )
        outcomes.append(outcome)
        session = outcome.session
    return outcomes


def test_only_a_confident_stop_asks_for_the_verdict():
    plain = closed_loop(live_session(p := personalizer.create(), planned_iterations=300), p, 150)
    q = personalizer.create()
    asked = closed_loop(live_session(q, planned_iterations=300, stop_when_confident=True), q, 150)
    assert [o.row["theta"] for o in asked] == [o.row["theta"] for o in plain]
    assert not any(o.may_be_confident for o in plain)
    assert any(o.may_be_confident for o in asked)


def test_state_text_is_json_and_refuses_nan():
    p = personalizer.create()
    p.update(120.0)
    assert json.loads(step.encode(p.changing_state)) == p.changing_state
    assert step.encode({"x": None, "y": [1.5]}) == '{"x":null,"y":[1.5]}'
    with pytest.raises(ValueError):
        step.encode({"theta": [float("nan")]})
