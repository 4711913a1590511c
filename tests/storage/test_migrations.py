"""Migrations build exactly the models' schema, on SQLite and PostgreSQL, both ways."""

import argparse
from datetime import UTC, datetime
from json import dumps, loads
from pathlib import Path

import numpy as np
import pytest
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import JSON, CheckConstraint, Connection, Engine, bindparam, inspect, text
from sqlalchemy.exc import IntegrityError

import personalizer
import storage
from personalizer import GreyBoxPersonalizer
from storage import cli
from storage.migrate import downgrade, upgrade
from storage.models import Base


def schema_differences(engine: Engine) -> list[object]:
    with engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"compare_type": True})
        return compare_metadata(context, Base.metadata)


def check_constraints(engine: Engine) -> dict[str, set[str]]:
    inspector = inspect(engine)
    return {
        table: {c["name"] for c in inspector.get_check_constraints(table)}
        for table in Base.metadata.tables
    }


def test_upgrade_head_on_an_empty_database_gives_exactly_the_models_schema(empty_database_url):
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine)
        assert schema_differences(engine) == []
        # Autogenerate does not compare CHECK constraints; compare their names here.
        expected = {
            name: {c.name for c in table.constraints if isinstance(c, CheckConstraint)}
            for name, table in Base.metadata.tables.items()
        }
        assert check_constraints(engine) == expected
    finally:
        engine.dispose()
    assert expected["iterations"] == {
        "ck_iterations_index_positive",
        "ck_iterations_score_unless_discarded",
    }


def test_downgrade_to_base_and_upgrade_again_round_trips(engine):
    downgrade(engine, "base")
    assert inspect(engine).get_table_names() == ["alembic_version"]
    upgrade(engine)
    assert schema_differences(engine) == []


def test_db_upgrade_command_migrates_the_given_database(empty_database_url):
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["upgrade", "--database-url", empty_database_url])
    assert args.handler(args) == 0
    engine = storage.make_engine(empty_database_url)
    try:
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_db_upgrade_defaults_to_a_sqlite_file_in_data(tmp_path: Path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(cli.DATABASE_URL_VARIABLE, raising=False)
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["upgrade"])
    assert args.database_url == storage.DEFAULT_DATABASE_URL == "sqlite:///./data/synergyfit.db"
    assert args.handler(args) == 0
    assert (tmp_path / "data" / "synergyfit.db").is_file()


def test_upgrade_is_idempotent(engine):
    upgrade(engine)
    assert schema_differences(engine) == []


def add_clinician_and_patient(db: Connection, now: datetime) -> None:
    """Clinician 1 and patient 1, written as SQL (the models may have moved on)."""
    db.execute(
        text(
            "INSERT INTO clinicians (id, email, display_name, password_hash, role, "
            "active, created_at) VALUES (1, 'a@b.c', 'A', 'x', 'admin', true, :now)"
        ),
        {"now": now},
    )
    db.execute(
        text(
            "INSERT INTO patients (id, code, created_by_id, created_at) VALUES (1, 'P-1', 1, :now)"
        ),
        {"now": now},
    )


def add_clinic_clinician_and_patient(db: Connection, now: datetime) -> None:
    """Clinic 1 with clinician 1 and patient 1, as SQL (from 0007 on: clinics)."""
    db.execute(
        text("INSERT INTO clinics (id, name, created_at) VALUES (1, 'North', :now)"),
        {"now": now},
    )
    db.execute(
        text(
            "INSERT INTO clinicians (id, clinic_id, email, display_name, password_hash, "
            "role, active, created_at) VALUES (1, 1, 'a@b.c', 'A', 'x', 'admin', true, :now)"
        ),
        {"now": now},
    )
    db.execute(
        text(
            "INSERT INTO patients (id, clinic_id, code, created_by_id, created_at) "
            "VALUES (1, 1, 'P-1', 1, :now)"
        ),
        {"now": now},
    )


def test_0003_keeps_converged_synergies_and_leaves_unconverged_ones_for_a_decision(
    empty_database_url,
):
    """An earlier version made every finished session's θ the patient's; after the
    migration only the converged ones stay accepted, the others wait for a clinician."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0002")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinician_and_patient(db, now)
            for session_id, state, theta, converged in (
                (1, "finished", 1.62, True),
                (2, "finished", 2.045, False),
                (3, "stopped", None, None),
            ):
                db.execute(
                    text(
                        "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                        "personalizer_kind, personalizer_settings, start_theta, "
                        "planned_iterations, state, created_at, next_iteration, theta, "
                        "theta_hat, personalizer_state, personalized_theta, converged) VALUES "
                        "(:id, 1, 1, 'connected', 'bayes-quadratic', '{}', 1.0, 40, :state, "
                        ":now, 41, 1.0, 1.0, '{}', :theta, :converged)"
                    ),
                    {
                        "id": session_id,
                        "state": state,
                        "now": now,
                        "theta": theta,
                        "converged": converged,
                    },
                )
                if theta is not None:
                    db.execute(
                        text(
                            "INSERT INTO personalized_synergies (patient_id, session_id, theta, "
                            "converged, evidence, created_at) VALUES "
                            "(1, :id, :theta, :converged, '{\"spread\": 0.01}', :now)"
                        ),
                        {"id": session_id, "theta": theta, "converged": converged, "now": now},
                    )
        upgrade(engine)
        with storage.make_sessionmaker(engine)() as db:
            converged, unconverged, stopped = (storage.get_session(db, i) for i in (1, 2, 3))
            assert (converged.accepted, converged.end_reason, converged.result["theta"]) == (
                True,
                "planned",
                1.62,
            )
            assert converged.result["verdict"] == "converged"
            assert converged.result["evidence"] == {"spread": 0.01}
            assert (unconverged.accepted, unconverged.result["verdict"]) == (None, "not-converged")
            assert (stopped.end_reason, stopped.result) == ("stopped", None)
            synergy = storage.accepted_synergy(db, 1)
            assert (synergy.session_id, synergy.theta, synergy.accepted_by_id) == (1, 1.62, None)
            assert [s.session_id for s in storage.personalized_synergies(db, 1)] == [1]
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_0005_stores_the_personalizer_once_and_iterations_without_state_copies(empty_database_url):
    """Kind and settings leave the stored state (the settings it ran with win over
    a drifted column), iteration rows lose their state copies, and the session resumes."""
    p = GreyBoxPersonalizer()
    for score in (120.0, 131.0, 118.0):
        p.update(score)
    settings = loads(dumps(p.state["settings"]))  # as JSON holds them: lists, not tuples
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0003")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinician_and_patient(db, now)
            db.execute(
                text(
                    "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                    "personalizer_kind, personalizer_settings, start_theta, planned_iterations, "
                    "state, created_at, next_iteration, theta, theta_hat, personalizer_state, "
                    "stop_when_confident) VALUES (1, 1, 1, 'connected', 'grey-box', "
                    "'{\"drifted\": true}', 1.0, 40, 'running', :now, 4, :theta, :theta_hat, "
                    ":state, false)"
                ),
                {"now": now, "theta": p.theta, "theta_hat": p.theta_hat, "state": dumps(p.state)},
            )
            db.execute(
                text(
                    'INSERT INTO iterations (session_id, "index", theta, theta_hat, score, '
                    "discarded, held, personalizer_state, task_state, received_at) VALUES "
                    "(1, 3, 1.0, 1.0, 118.0, false, false, :state, '{}', :now)"
                ),
                {"now": now, "state": dumps(p.state)},
            )
        upgrade(engine)
        assert {c["name"] for c in inspect(engine).get_columns("iterations")}.isdisjoint(
            {"personalizer_state", "task_state"}
        )
        with storage.make_sessionmaker(engine)() as db:
            session = storage.get_session(db, 1)
            ranged = {"theta_min": session.theta_min, "theta_max": session.theta_max}
            assert session.personalizer_settings | ranged == settings  # the range: columns
            assert "kind" not in session.personalizer_state
            assert "settings" not in session.personalizer_state
            again = personalizer.from_state(
                {"kind": p.kind, "settings": session.personalizer_settings | ranged}
                | session.personalizer_state
            )
            assert (again.theta, again.theta_hat, again.iteration) == (
                p.theta,
                p.theta_hat,
                p.iteration,
            )
        downgrade(engine, "0003")
        with engine.connect() as db:
            state = db.execute(text("SELECT personalizer_state FROM fitting_sessions")).scalar()
        state = state if isinstance(state, dict) else loads(state)
        assert (state["kind"], state["settings"]) == ("grey-box", settings)
    finally:
        engine.dispose()


def test_0008_adds_archiving_without_touching_the_rows_and_downgrades_keeping_them(
    empty_database_url,
):
    """Patients and sessions gain `archived_at` (null: not archived); going back
    drops only that column, with every row, and the one-live-session index, kept."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0007_clinics")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, now)
            for session_id, state in ((1, "finished"), (2, "finished"), (3, "running")):
                db.execute(
                    text(
                        "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                        "personalizer_kind, personalizer_settings, start_theta, "
                        "planned_iterations, state, created_at, next_iteration, theta, "
                        "theta_hat, personalizer_state, stop_when_confident) VALUES (:id, 1, 1, "
                        "'connected', 'grey-box', '{}', 1.0, 40, :state, :now, 41, 1.2, 1.3, "
                        "'{}', false)"
                    ),
                    {"id": session_id, "state": state, "now": now},
                )
        upgrade(engine)
        assert schema_differences(engine) == []
        with storage.make_sessionmaker(engine)() as db:
            assert storage.get_patient(db, 1).archived_at is None
            sessions = storage.list_sessions(db, patient_id=1)
            assert [(s.id, s.state, s.theta, s.archived_at) for s in sessions] == [
                (3, "running", 1.2, None),
                (2, "finished", 1.2, None),
                (1, "finished", 1.2, None),
            ]
            storage.archive_session(db, 1)
            db.commit()
        downgrade(engine, "0007_clinics")
        for table in ("patients", "fitting_sessions"):
            assert "archived_at" not in {c["name"] for c in inspect(engine).get_columns(table)}
        with engine.begin() as db:
            kept = db.execute(text("SELECT id, state FROM fitting_sessions ORDER BY id")).all()
            assert [tuple(row) for row in kept] == [
                (1, "finished"),
                (2, "finished"),
                (3, "running"),
            ]
            assert db.execute(text("SELECT code FROM patients")).scalar_one() == "P-1"
            # still one live session a patient: the index kept its condition
            with pytest.raises(IntegrityError), db.begin_nested():
                db.execute(text("UPDATE fitting_sessions SET state = 'paused' WHERE id = 2"))
        upgrade(engine)
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_0009_moves_the_range_out_of_the_settings_into_the_session(empty_database_url):
    """The range a session's settings held becomes its columns (the default where they held
    none) and leaves the settings; `imported` is a task; going back puts the range back."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0008_archive")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, now)
            for session_id, kind, settings in (
                (1, "bayes-quadratic", {"theta_min": 0.9, "theta_max": 2.2, "max_step": 0.05}),
                (2, "grey-box", {"theta_min": 0.8, "theta_max": 2.4, "dither_amplitude": 0.02}),
                (3, "grey-box", {}),
            ):
                db.execute(
                    text(
                        "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                        "personalizer_kind, personalizer_settings, start_theta, "
                        "planned_iterations, state, created_at, next_iteration, theta, "
                        "theta_hat, personalizer_state, stop_when_confident) VALUES (:id, 1, 1, "
                        "'connected', :kind, :settings, 1.0, 40, 'finished', :now, 41, 1.2, 1.3, "
                        "'{}', false)"
                    ),
                    {"id": session_id, "kind": kind, "settings": dumps(settings), "now": now},
                )
        upgrade(engine)
        assert schema_differences(engine) == []
        with storage.make_sessionmaker(engine)() as db:
            sessions = {s.id: s for s in storage.list_sessions(db, patient_id=1)}
            ranges = {k: (s.theta_min, s.theta_max, s.max_step) for k, s in sessions.items()}
            assert ranges == {1: (0.9, 2.2, 0.05), 2: (0.8, 2.4, 0.1), 3: (0.8, 2.4, 0.1)}
            assert [sessions[k].personalizer_settings for k in (1, 2, 3)] == [
                {},
                {"dither_amplitude": 0.02},
                {},
            ]
            sessions[3].task_kind = storage.TaskKind.imported
            db.commit()
        downgrade(engine, "0008_archive")
        assert "max_step" not in {
            c["name"] for c in inspect(engine).get_columns("fitting_sessions")
        }
        with engine.connect() as db:
            rows = db.execute(
                text(
                    "SELECT id, task_kind, personalizer_settings FROM fitting_sessions ORDER BY id"
                )
            ).all()
        settings = [r[2] if isinstance(r[2], dict) else loads(r[2]) for r in rows]
        assert settings == [
            {"theta_min": 0.9, "theta_max": 2.2, "max_step": 0.05},
            {"theta_min": 0.8, "theta_max": 2.4, "dither_amplitude": 0.02},
            {"theta_min": 0.8, "theta_max": 2.4},
        ]
        assert [r[1] for r in rows] == ["connected"] * 3
        upgrade(engine)
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_0011_adds_signatures_keeping_earlier_decisions_and_downgrades_keeping_them(
    empty_database_url,
):
    """An acceptance made before signatures stays the patient's θ, unsigned and not revoked;
    a signed revocation made after is dropped with its table going back, the acceptance kept."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0010_sign_outs")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, now)
            for statement in (
                "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                "personalizer_kind, personalizer_settings, start_theta, planned_iterations, "
                "state, created_at, next_iteration, theta, theta_hat, personalizer_state, "
                "stop_when_confident, accepted, decided_by_id, decided_at, theta_min, theta_max, "
                "max_step) VALUES (1, 1, 1, 'connected', 'grey-box', '{}', 1.0, 40, 'finished', "
                ":now, 41, 1.2, 1.3, '{}', false, true, 1, :now, 0.8, 2.4, 0.1)",
                "INSERT INTO personalized_synergies (id, patient_id, session_id, theta, "
                "accepted_by_id, created_at) VALUES (1, 1, 1, 1.62, 1, :now)",
            ):
                db.execute(text(statement), {"now": now})
        upgrade(engine)
        assert schema_differences(engine) == []
        with storage.make_sessionmaker(engine)() as db:
            synergy = storage.accepted_synergy(db, 1)
            assert (synergy.theta, synergy.revoked_at) == (1.62, None)
            assert storage.signatures_of(db, 1) == []
            storage.revoke_acceptance(db, 1, 1, "wrong arm")
            db.commit()
            assert storage.accepted_synergy(db, 1) is None
            [signature] = storage.signatures_of(db, 1)
            assert (signature.action, signature.reason) == ("revoke", "wrong arm")
        downgrade(engine, "0010_sign_outs")
        assert "signatures" not in inspect(engine).get_table_names()
        with engine.begin() as db:
            kept = db.execute(text("SELECT session_id, theta FROM personalized_synergies")).all()
            assert [tuple(row) for row in kept] == [(1, 1.62)]
        upgrade(engine)
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_0013_turns_the_pause_sentences_into_their_code_and_back(empty_database_url):
    """The service's one pause reason was stored as a sentence; it becomes its code, and a
    clinician's pause (no reason) stays without one."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0012_prosthesis")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        sentence = "10 failed reaches in a row: check the task and the patient, then resume or stop"
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, now)
            db.execute(
                text(
                    "INSERT INTO patients (id, clinic_id, code, created_by_id, created_at) "
                    "VALUES (2, 1, 'P-2', 1, :now)"
                ),
                {"now": now},
            )
            for session_id, reason in ((1, sentence), (2, None)):
                db.execute(
                    text(
                        "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                        "personalizer_kind, personalizer_settings, start_theta, "
                        "planned_iterations, state, created_at, next_iteration, theta, "
                        "theta_hat, personalizer_state, stop_when_confident, pause_reason, "
                        "theta_min, theta_max, max_step) VALUES (:id, :id, 1, 'connected', "
                        "'grey-box', '{}', 1.0, 40, 'paused', :now, 41, 1.2, 1.3, '{}', false, "
                        ":reason, 0.8, 2.4, 0.1)"
                    ),
                    {"id": session_id, "now": now, "reason": reason},
                )
        upgrade(engine)
        with storage.make_sessionmaker(engine)() as db:
            reasons = [storage.get_session(db, i).pause_reason for i in (1, 2)]
            assert reasons == [storage.PauseReason.failed_reaches, None]
        downgrade(engine, "0012_prosthesis")
        with engine.begin() as db:
            kept = db.execute(text("SELECT pause_reason FROM fitting_sessions ORDER BY id"))
            assert list(kept.scalars()) == [sentence, None]
    finally:
        engine.dispose()


def test_0012_adds_the_patient_record_and_prosthesis_history_keeping_the_patients(
    empty_database_url,
):
    """Patients gain their amputation, residual limb and prosthesis (empty for those before);
    going back drops those and the prosthesis history, every patient kept."""
    engine = storage.make_engine(empty_database_url)
    try:
        upgrade(engine, "0011_signatures")
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, datetime(2026, 1, 5, 9, 30, tzinfo=UTC))
        upgrade(engine)
        assert schema_differences(engine) == []
        with storage.make_sessionmaker(engine)() as db:
            patient = storage.get_patient(db, 1)
            assert (patient.amputation_level, patient.prosthesis_serial) == (None, None)
            patient.amputation_level = storage.AmputationLevel.transhumeral
            patient.residual_limb_cm = 15.0
            db.commit()
        downgrade(engine, "0011_signatures")
        assert "prosthesis_configurations" not in inspect(engine).get_table_names()
        with engine.begin() as db:
            assert db.execute(text("SELECT code FROM patients")).scalar_one() == "P-1"
        upgrade(engine)
        assert schema_differences(engine) == []
    finally:
        engine.dispose()


def test_0015_packs_the_trajectories_and_unpacks_them_on_the_way_back(empty_database_url):
    """Every stored trajectory becomes its packed form, read back within half a micro-unit
    (other values kept as they were), and JSON again after a downgrade."""
    engine = storage.make_engine(empty_database_url)
    t = [i / 90 for i in range(200)]
    arm = {"t": t, "hand": [[0.1 * x, 1.1, 0.3 - x / 7] for x in t], "elbow": [1.5 - x for x in t]}
    odd = {"note": "no series", "t": [0, 1]}
    try:
        upgrade(engine, "0014_sign_in_counts")
        now = datetime(2026, 1, 5, 9, 30, tzinfo=UTC)
        with engine.begin() as db:
            add_clinic_clinician_and_patient(db, now)
            db.execute(
                text(
                    "INSERT INTO fitting_sessions (id, patient_id, clinician_id, task_kind, "
                    "personalizer_kind, personalizer_settings, start_theta, "
                    "planned_iterations, state, created_at, next_iteration, theta, "
                    "theta_hat, personalizer_state, stop_when_confident, "
                    "theta_min, theta_max, max_step) VALUES (1, 1, 1, 'connected', "
                    "'grey-box', '{}', 1.0, 40, 'running', :now, 4, 1.2, 1.3, '{}', false, "
                    "0.8, 2.4, 0.1)"
                ),
                {"now": now},
            )
            for index, trajectory in ((1, arm), (2, None), (3, odd)):
                db.execute(
                    text(
                        'INSERT INTO iterations (session_id, "index", theta, theta_hat, score, '
                        "discarded, held, trajectory, received_at) VALUES "
                        "(1, :index, 1.0, 1.0, 118.0, false, false, :trajectory, :now)"
                    ).bindparams(bindparam("trajectory", type_=JSON())),
                    {"now": now, "index": index, "trajectory": trajectory},
                )
        upgrade(engine)
        with engine.connect() as db:
            raw = db.execute(text('SELECT trajectory FROM iterations ORDER BY "index"')).scalars()
            kinds = [None if b is None else bytes(b[:2]) for b in raw]
        assert kinds == [b"T1", None, b"J1"]
        with storage.make_sessionmaker(engine)() as db:
            stored = [row.trajectory for row in storage.list_iterations(db, 1)]
        assert stored[1:] == [None, odd]
        assert stored[0].keys() == arm.keys()
        for name, values in arm.items():
            assert abs(np.asarray(stored[0][name]) - np.asarray(values)).max() <= 5e-7
        downgrade(engine, "0014_sign_in_counts")
        with engine.connect() as db:
            rows = db.execute(text('SELECT trajectory FROM iterations ORDER BY "index"'))
            back = [loads(v) if isinstance(v, str) else v for v in rows.scalars()]
        assert back[0] == stored[0] and back[2] == odd and back[1] in (None, "null")
    finally:
        engine.dispose()
