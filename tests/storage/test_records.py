"""Clinicians, patients, the session lifecycle, personalized synergies, tokens, audit log."""

import pytest
from argon2 import PasswordHasher
from sqlalchemy import delete, update
from sqlalchemy.exc import IntegrityError

import storage
from storage import (
    AlreadyExists,
    EndReason,
    NotFound,
    PatientHasSessions,
    Role,
    SessionState,
    WrongState,
)


def test_clinicians_sign_in_by_email_in_any_case_with_the_right_password_only(
    db, clinic, quick_hashes
):
    admin = storage.create_clinician(
        db, " Grace@Example.org ", "s3cret!", "Grace", Role.admin, clinic_id=clinic.id
    )
    db.commit()
    assert admin.email == "grace@example.org"
    assert admin.password_hash.startswith("$argon2id$")
    assert storage.authenticate(db, "GRACE@example.org", "s3cret!") == [admin]
    assert storage.authenticate(db, "grace@example.org", "wrong") == []
    assert storage.authenticate(db, "nobody@example.org", "s3cret!") == []
    admin.active = False
    assert storage.authenticate(db, "grace@example.org", "s3cret!") == []
    with pytest.raises(AlreadyExists):
        storage.create_clinician(db, "grace@EXAMPLE.org", "other", "Grace", clinic_id=clinic.id)
    assert storage.count_clinicians(db) == 1


def test_signing_in_upgrades_a_hash_made_with_weaker_parameters(
    db, clinic, quick_hashes, monkeypatch
):
    clinician = storage.create_clinician(
        db, "ada@example.org", "s3cret!", "Ada", clinic_id=clinic.id
    )
    weak = clinician.password_hash
    monkeypatch.setattr(storage.clinicians, "_hasher", PasswordHasher())
    assert storage.authenticate(db, "ada@example.org", "s3cret!") == [clinician]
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


RESULT = {"theta": 1.62, "sd": 0.03, "verdict": "converged", "applied_range": [1.5, 1.7]}


def test_a_session_goes_created_running_paused_running_finished(db, patient, new_session):
    session = new_session()
    assert (session.state, session.next_iteration, session.start_theta) == ("created", 1, 1.0)
    storage.start_session(db, session.id)
    storage.pause_session(db, session.id, storage.PauseReason.failed_reaches)
    assert session.pause_reason == "failed-reaches"
    storage.resume_session(db, session.id)
    assert session.pause_reason is None
    storage.finish_session(db, session.id, end_reason=EndReason.planned, result=RESULT)
    db.commit()
    db.expunge_all()
    session = storage.get_session(db, session.id)
    assert session.state is SessionState.finished
    assert (session.result, session.end_reason, session.accepted) == (RESULT, "planned", None)
    assert session.started_at <= session.ended_at
    assert storage.accepted_synergy(db, patient.id) is None  # a result alone is not the θ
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


def test_a_stopped_session_keeps_its_result_and_cannot_be_accepted(
    db, patient, clinician, running_session
):
    storage.stop_session(db, running_session.id, result=RESULT)
    with pytest.raises(WrongState):
        storage.finish_session(db, running_session.id, end_reason=EndReason.planned, result={})
    with pytest.raises(WrongState):
        storage.accept_result(db, running_session.id, clinician.id, 1.62)
    db.commit()
    assert running_session.end_reason == "stopped" and running_session.result == RESULT
    assert storage.accepted_synergy(db, patient.id) is None


def test_a_result_is_accepted_or_rejected_once_and_the_newest_accepted_is_the_patients(
    db, patient, clinician, new_session
):
    thetas = []
    for theta in (1.4, 1.7, 1.9):
        session = new_session()
        storage.start_session(db, session.id)
        storage.finish_session(
            db, session.id, end_reason=EndReason.confident, result={**RESULT, "theta": theta}
        )
        thetas.append((session.id, theta))
    (first, theta_1), (second, _), (third, theta_3) = thetas
    storage.accept_result(db, first, clinician.id, theta_1)
    storage.reject_result(db, second, clinician.id, "noisy reaches")
    db.commit()
    assert storage.accepted_synergy(db, patient.id).theta == theta_1
    for decide in (
        lambda: storage.accept_result(db, second, clinician.id, 1.7),
        lambda: storage.reject_result(db, first, clinician.id, "again"),
    ):
        with pytest.raises(storage.AlreadyDecided):
            decide()
    storage.accept_result(db, third, clinician.id, theta_3 - 0.05)  # the clinician's own θ
    db.commit()
    newest = storage.accepted_synergy(db, patient.id)
    assert (newest.session_id, newest.theta, newest.accepted_by_id) == (
        third,
        theta_3 - 0.05,
        clinician.id,
    )
    assert [s.session_id for s in storage.personalized_synergies(db, patient.id)] == [first, third]
    assert storage.get_session(db, second).accepted is False
    storage.revoke_acceptance(db, third, clinician.id, "wrong arm")
    db.commit()
    assert storage.accepted_synergy(db, patient.id).session_id == first  # the one before
    assert [s.session_id for s in storage.personalized_synergies(db, patient.id)] == [first, third]
    with pytest.raises(storage.NotAccepted):
        storage.revoke_acceptance(db, third, clinician.id, "twice")
    actions = [(s.session_id, s.action, s.reason) for s in storage.signatures_of(db, third)]
    assert actions == [(third, "accept", None), (third, "revoke", "wrong arm")]


def test_one_live_session_per_patient_even_past_the_check(db, clinician, patient, new_session):
    first, second = new_session(), new_session()
    storage.start_session(db, first.id)
    db.commit()
    with pytest.raises(storage.AnotherSessionLive) as refused:
        storage.start_session(db, second.id)
    assert refused.value.other_session_id == first.id
    # The database itself refuses a second live session (two processes racing past the check).
    with pytest.raises(IntegrityError):
        db.execute(
            update(storage.FittingSession)
            .where(storage.FittingSession.id == second.id)
            .values(state=SessionState.paused)
        )
    db.rollback()
    other = storage.create_patient(db, "P-002", clinician.id)
    storage.start_session(db, new_session(other.id).id)  # another patient's is fine
    storage.stop_session(db, first.id)
    storage.start_session(db, second.id)  # and so is the next one once the first ended
    db.commit()


def test_hold_only_while_live(db, clinician, new_session, running_session):
    assert storage.hold_theta(db, running_session.id, 1.6).held_theta == 1.6
    assert storage.hold_theta(db, running_session.id, None).held_theta is None
    other = storage.create_patient(db, "P-002", clinician.id)
    with pytest.raises(WrongState):
        storage.hold_theta(db, new_session(other.id).id, 1.6)


def test_no_new_session_while_the_patient_has_a_live_one(db, new_session, running_session):
    with pytest.raises(storage.AnotherSessionLive) as refused:
        new_session()
    assert refused.value.other_session_id == running_session.id
    assert "before creating another" in str(refused.value)


def test_notes_are_kept_in_order_with_their_author(db, clinician, running_session):
    storage.add_note(db, running_session.id, clinician.id, "socket rubbing at the elbow")
    storage.add_note(db, running_session.id, clinician.id, "refitted; better")
    db.commit()
    notes = storage.list_notes(db, running_session.id)
    assert [n.text for n in notes] == ["socket rubbing at the elbow", "refitted; better"]
    assert {n.clinician_id for n in notes} == {clinician.id}
    assert notes[0].at <= notes[1].at


def test_a_failed_session_says_why_and_restart_finds_only_live_ones(db, clinician, new_session):
    other = storage.create_patient(db, "P-002", clinician.id)
    failed, live = new_session(), new_session(other.id)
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
    assert storage.device_token_matches(db, running_session.id, first)
    second = storage.issue_device_token(db, running_session.id)
    assert storage.device_token_matches(db, running_session.id, second)
    assert not storage.device_token_matches(db, running_session.id, first)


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
