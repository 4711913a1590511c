"""Clinics keep patients apart, on SQLite and PostgreSQL; migrated data joins a default clinic."""

import pytest
from sqlalchemy import select, text

import storage
from storage.migrate import downgrade, upgrade


def test_a_patient_of_another_clinic_is_not_found(db, clinician, patient, running_session):
    other = storage.create_clinic(db, "South clinic")
    db.commit()
    assert storage.get_patient(db, patient.id, clinic_id=clinician.clinic_id) == patient
    assert storage.get_session(db, running_session.id, clinic_id=clinician.clinic_id)
    with pytest.raises(storage.NotFound):
        storage.get_patient(db, patient.id, clinic_id=other.id)
    with pytest.raises(storage.NotFound):
        storage.get_session(db, running_session.id, clinic_id=other.id)
    assert storage.list_patients(db, clinic_id=other.id) == []


def test_two_clinics_may_each_have_a_patient_p001(db, clinician, patient, password_hash):
    south = storage.create_clinic(db, "South clinic")
    colleague = storage.Clinician(
        email="bo@example.org",
        display_name="Dr Bo",
        password_hash=password_hash,
        clinic_id=south.id,
    )
    db.add(colleague)
    db.flush()
    theirs = storage.create_patient(db, "P-001", colleague.id)
    db.commit()
    assert (theirs.clinic_id, patient.clinic_id) == (south.id, clinician.clinic_id)
    with pytest.raises(storage.AlreadyExists):
        storage.create_patient(db, "P-001", colleague.id)
    with pytest.raises(storage.NotFound, match="several clinics"):
        storage.get_patient_by_code(db, "P-001")
    assert storage.get_patient_by_code(db, "P-001", clinic_id=south.id) == theirs


def test_the_migration_puts_existing_clinicians_and_patients_in_a_default_clinic(engine):
    downgrade(engine, "0006_simulation_leases")
    with engine.begin() as connection:
        connection.execute(
            text(
                "INSERT INTO clinicians (email, display_name, password_hash, role, active,"
                " created_at) VALUES ('ada@example.org', 'Dr Ada', 'x', 'admin', true, :at)"
            ),
            {"at": "2026-01-02 03:04:05+00:00"},
        )
        connection.execute(
            text(
                "INSERT INTO patients (code, created_by_id, created_at)"
                " SELECT 'P-001', id, :at FROM clinicians"
            ),
            {"at": "2026-01-02 03:04:05+00:00"},
        )
    upgrade(engine)
    with storage.make_sessionmaker(engine)() as db:
        (clinic,) = db.scalars(select(storage.Clinic)).all()
        assert clinic.name == "Default clinic"
        ada = storage.get_clinician_by_email(db, "ada@example.org")
        assert ada.clinic_id == clinic.id
        assert storage.get_patient_by_code(db, "P-001").clinic_id == clinic.id
        assert storage.create_clinic(db, "South clinic").id == 2  # the id sequence moved on
        db.commit()


def test_the_migration_of_an_empty_database_makes_no_clinic(db):
    assert db.scalars(select(storage.Clinic)).all() == []
