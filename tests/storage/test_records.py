"""Clinicians, patients, the session lifecycle, personalized synergies, tokens, audit log."""

import pytest
from argon2 import PasswordHasher
from sqlalchemy import delete
from sqlalchemy.exc import IntegrityError

import storage
from storage import AlreadyExists, NotFound, PatientHasSessions, Role, SessionState, WrongState


@pytest.fixture
def quick_hashes(monkeypatch):
    """Cheap argon2 parameters: the real ones take about half a second per hash."""
    monkeypatch.setattr(
        storage.clinicians, "_hasher", PasswordHasher(time_cost=1, memory_cost=64, parallelism=1)
    )


def test_clinicians_sign_in_by_email_in_any_case_with_the_right_password_only(db, quick_hashes):
    admin = storage.create_clinician(db, " Grace@Example.org ", "s3cret!", "Grace", Role.admin)
    db.commit()
    assert admin.email == "grace@example.org"
    assert admin.password_hash.startswith("$argon2id$")
    assert storage.authenticate(db, "GRACE@example.org", "s3cret!") == admin
    assert storage.authenticate(db, "grace@example.org", "wrong") is None
    assert storage.authenticate(db, "nobody@example.org", "s3cret!") is None
    admin.active = False
    assert storage.authenticate(db, "grace@example.org", "s3cret!") is None
    with pytest.raises(AlreadyExists):
        storage.create_clinician(db, "grace@EXAMPLE.org", "other", "Grace again")
    assert storage.count_clinicians(db) == 1


def test_signing_in_upgrades_a_hash_made_with_weaker_parameters(db, quick_hashes, monkeypatch):
    clinician = storage.create_clinician(db, "ada@example.org", "s3cret!", "Ada")
    weak = clinician.password_hash
    monkeypatch.setattr(storage.clinicians, "_hasher", PasswordHasher())
    assert storage.authenticate(db, "ada@example.org", "s3cret!") == clinician
    assert clinician.password_hash != weak
    assert PasswordHasher().verify(clinician.password_hash, "s3cret!")


def test_patient_codes_are_unique_and_patients_list_by_code(db, clinician):
    storage.create_patient(db, "P-002", clinician.id)
    storage.create_patient(db, "P-001", clinician.id, upper_arm_cm=30.5, forearm_cm=44.0)
    db.commit()
    with pytest.raises(AlreadyExists):
        storage.create_patient(db, "P-001", clinician.id)
    assert [p.code for p in storage.list_patients(db)] == ["P-001", "P-002"]
    with pytest.raises(NotFound):
        storage.get_patient(db, 999)


def test_a_patient_with_sessions_is_not_deleted(db, patient, running_session):
    with pytest.raises(PatientHasSessions):
        storage.delete_patient(db, patient.id)
    # ...and the database refuses it too, should anything go around `delete_patient`.
    with pytest.raises(IntegrityError):
        db.execute(delete(storage.Patient).where(storage.Patient.id == patient.id))
    db.rollback()
    assert storage.get_patient(db, patient.id).code == "P-001"


def test_a_patient_without_sessions_can_be_deleted(db, clinician):
    patient = storage.create_patient(db, "P-009", clinician.id)
    db.commit()
    storage.delete_patient(db, patient.id)
    db.commit()
    with pytest.raises(NotFound):
        storage.get_patient(db, patient.id)


def test_a_session_goes_created_running_paused_running_finished(db, patient, new_session):
    session = new_session()
    assert (session.state, session.next_iteration, session.start_theta) == ("created", 1, 1.0)
    storage.start_session(db, session.id)
    storage.pause_session(db, session.id)
    storage.resume_session(db, session.id)
    synergy = storage.finish_session(
        db, session.id, personalized_theta=1.62, converged=True, evidence={"last_25_mean": 88.0}
    )
    db.commit()
    db.expunge_all()
    session = storage.get_session(db, session.id)
    assert session.state is SessionState.finished
    assert (session.personalized_theta, session.converged) == (1.62, True)
    assert session.started_at <= session.ended_at
    assert [s.id for s in storage.personalized_synergies(db, patient.id)] == [synergy.id]
    assert storage.latest_personalized_theta(db, patient.id) == 1.62
    with pytest.raises(WrongState):
        storage.stop_session(db, session.id)


@pytest.mark.parametrize(
    ("done", "refused"),
    [
        ((), storage.pause_session),
        ((), storage.resume_session),
        ((storage.start_session,), storage.start_session),
        ((storage.start_session, storage.stop_session), storage.resume_session),
        ((storage.start_session, storage.stop_session), storage.start_session),
    ],
)
def test_transitions_out_of_order_are_refused(db, new_session, done, refused):
    session = new_session()
    for transition in done:
        transition(db, session.id)
    with pytest.raises(WrongState):
        refused(db, session.id)


def test_a_stopped_session_leaves_no_personalized_synergy(db, patient, running_session):
    storage.stop_session(db, running_session.id)
    with pytest.raises(WrongState):
        storage.finish_session(
            db, running_session.id, personalized_theta=1.5, converged=False, evidence={}
        )
    db.commit()
    assert storage.latest_personalized_theta(db, patient.id) is None


def test_a_failed_session_says_why_and_restart_finds_only_live_ones(db, new_session):
    failed, live = new_session(), new_session()
    storage.start_session(db, failed.id)
    storage.start_session(db, live.id)
    storage.fail_session(db, failed.id, "task source lost")
    db.commit()
    assert storage.get_session(db, failed.id).failure == "task source lost"
    resumable = storage.list_sessions(db, states=(SessionState.running, SessionState.paused))
    assert [s.id for s in resumable] == [live.id]


def test_a_device_token_is_shown_once_stored_hashed_and_replaced_by_a_new_one(db, running_session):
    first = storage.issue_device_token(db, running_session.id)
    db.commit()
    assert first not in running_session.device_token_hash
    assert storage.device_token_matches(running_session, first)
    second = storage.issue_device_token(db, running_session.id)
    assert storage.device_token_matches(running_session, second)
    assert not storage.device_token_matches(running_session, first)


def test_the_audit_log_commits_with_the_action_and_outlives_the_patient(db, clinician):
    patient = storage.create_patient(db, "P-007", clinician.id)
    storage.audit(db, "create", clinician.id, patient_id=patient.id, detail={"code": "P-007"})
    db.commit()
    storage.delete_patient(db, patient.id)
    storage.audit(db, "delete", clinician.id, patient_id=patient.id)
    storage.audit(db, "sign-in", clinician.id)
    db.commit()
    entries = storage.audit_log(db, patient_id=patient.id)
    assert [e.action for e in entries] == ["create", "delete"]
    assert entries[0].detail == {"code": "P-007"} and entries[0].at.tzinfo is not None
