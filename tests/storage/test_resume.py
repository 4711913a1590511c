"""Resume: a session rebuilt from the stored rows alone continues exactly as if never stopped."""

import gc
import json

import personalizer
import storage
from personalizer import SUBJECTS, GreyBoxPatient, GreyBoxPersonalizer

BEFORE, AFTER = 30, 25  # past the 8 initialisation iterations, so θ̂ is moving at the cut


def uninterrupted(reaches: int) -> list[tuple[float, float, float]]:
    p, patient = GreyBoxPersonalizer(), GreyBoxPatient(SUBJECTS["A"], seed=3)
    trajectory = []
    for _ in range(reaches):
        theta = p.theta
        score = patient.reach(theta)
        p.update(score)
        trajectory.append((theta, score, p.theta_hat))
    return trajectory


def run_from_database(url: str, session_id: int, reaches: int) -> None:
    """What a restarted service does: everything comes from the session row."""
    engine = storage.make_engine(url)
    with storage.make_sessionmaker(engine)() as db:
        session = storage.get_session(db, session_id)
        p = personalizer.from_state(session.personalizer_state)
        patient = GreyBoxPatient.from_state(session.task_state)
        index = session.next_iteration
        assert p.theta == session.theta
        for _ in range(reaches):
            theta = p.theta
            score = patient.reach(theta)
            p.update(score)
            last = p.last
            row = {
                "session_id": session_id,
                "index": index,
                "theta": theta,
                "theta_hat": p.theta_hat,
                "score": score,
                "filtered_score": last.filtered_score,
                "gradient": last.gradient,
                "curvature": last.curvature,
                "mode": last.mode,
            }
            storage.record_iteration(
                db,
                storage.Recording(
                    row,
                    next_theta=p.theta,
                    personalizer_state=json.dumps(p.state),
                    task_state=json.dumps(patient.state),
                ),
            )
            index += 1
    engine.dispose()


def test_a_session_rebuilt_from_the_database_continues_bit_identically(
    database_url, engine, db, patient, clinician
):
    p, subject = GreyBoxPersonalizer(), GreyBoxPatient(SUBJECTS["A"], seed=3)
    session = storage.create_session(
        db,
        patient.id,
        clinician.id,
        task_kind=storage.TaskKind.simulated,
        tuning=p.state["kind"],
        personalizer_settings=p.state["settings"],
        personalizer_state=p.state,
        theta=p.theta,
        theta_hat=p.theta_hat,
        planned_iterations=BEFORE + AFTER,
        safe_range=(0.8, 2.4, 0.1),
        seed=3,
        subject=subject.state["subjects"][0],
        task_state=subject.state,
    )
    storage.start_session(db, session.id)
    db.commit()
    session_id = session.id
    del p, subject, session
    db.close()
    engine.dispose()

    run_from_database(database_url, session_id, BEFORE)
    gc.collect()  # nothing of the first run survives but the database
    run_from_database(database_url, session_id, AFTER)

    with storage.make_sessionmaker(engine)() as check:
        stored = [
            (i.theta, i.score, i.theta_hat) for i in storage.list_iterations(check, session_id)
        ]
        assert [i.index for i in storage.list_iterations(check, session_id)] == list(
            range(1, BEFORE + AFTER + 1)
        )
    assert stored == uninterrupted(BEFORE + AFTER)  # exact: floats round-trip bit for bit
