"""Clinics keep patients apart, on SQLite and PostgreSQL; migrated data joins a default clinic;
an email has an account in each clinic that makes one, and each signs in."""

import threading
import time

import argon2
import pytest
from argon2 import PasswordHasher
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
        ada = storage.get_clinician_by_email(db, "ada@example.org", clinic_id=clinic.id)
        assert ada.clinic_id == clinic.id
        assert storage.get_patient_by_code(db, "P-001").clinic_id == clinic.id
        assert storage.create_clinic(db, "South clinic").id == 2  # the id sequence moved on
        db.commit()


def test_the_migration_of_an_empty_database_makes_no_clinic(db):
    assert db.scalars(select(storage.Clinic)).all() == []


@pytest.fixture
def hashes_made(monkeypatch, quick_hashes) -> list[int]:
    """How many argon2 hashes were computed (argon2-cffi's own, counted as they are made)."""
    made = [0]
    real = argon2._password_hasher.hash_secret

    def counted(*args, **kwargs):
        made[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(argon2._password_hasher, "hash_secret", counted)
    return made


def test_an_email_may_have_an_account_in_each_clinic_and_each_signs_in(db, clinic, quick_hashes):
    south = storage.create_clinic(db, "South clinic")
    north_ada = storage.create_clinician(
        db, "ada@example.org", "north pass", "Ada", clinic_id=clinic.id
    )
    south_ada = storage.create_clinician(
        db, "Ada@example.org", "south pass", "Ada", clinic_id=south.id
    )
    db.commit()
    assert storage.authenticate(db, "ada@example.org", "north pass") == [north_ada]
    assert storage.authenticate(db, "ada@example.org", "south pass") == [south_ada]
    assert storage.authenticate(db, "ada@example.org", "south pass", clinic_id=clinic.id) == []
    for look_alike in ("ADA@example.org", "ada\u0307@example.org"):  # the same; a dotted a
        with pytest.raises(storage.AlreadyExists):
            storage.create_clinician(db, look_alike, "another one", "Ada", clinic_id=south.id)
    storage.set_password(db, north_ada.id, "south pass")
    assert storage.authenticate(db, "ada@example.org", "south pass") == [north_ada, south_ada]
    assert storage.authenticate(db, "ada@example.org", "south pass", clinic_id=south.id) == [
        south_ada
    ]
    north_ada.active = False
    assert storage.authenticate(db, "ada@example.org", "south pass") == [south_ada]
    assert storage.get_clinician_by_email(db, "ada@example.org", clinic_id=clinic.id) == north_ada


def test_a_sign_in_costs_one_hash_whatever_the_clinics_that_know_the_email(db, clinic, hashes_made):
    """The time a sign-in takes tells nobody whether, or in how many clinics, an email has
    an account: one argon2 hash each time, right or wrong."""
    south = storage.create_clinic(db, "South clinic")
    storage.create_clinician(db, "ada@example.org", "north pass", "Ada", clinic_id=clinic.id)
    storage.create_clinician(db, "bo@example.org", "bo's pass", "Bo", clinic_id=clinic.id)
    db.commit()

    def hashes(email: str, password: str) -> int:
        before = hashes_made[0]
        storage.authenticate(db, email, password)
        return hashes_made[0] - before

    one_account = [hashes("ada@example.org", p) for p in ("north pass", "wrong")]
    unknown = hashes("nobody@example.org", "wrong")
    storage.create_clinician(db, "ada@example.org", "south pass", "Ada", clinic_id=south.id)
    db.commit()
    two_accounts = [hashes("ada@example.org", p) for p in ("north pass", "south pass", "wrong")]
    assert [*one_account, unknown, *two_accounts] == [1] * 6
    assert hashes("bo@example.org", "wrong") == 1


def test_a_hash_made_apart_joins_its_emails_salt_when_its_clinician_signs_in(db, clinic):
    """Two clinics making one email's accounts at the same moment give them two salts (two
    hashes a sign-in); the first sign-in of the later one gives it the first one's salt."""
    south = storage.create_clinic(db, "South clinic")
    first = storage.create_clinician(
        db, "ada@example.org", "north pass", "Ada", clinic_id=clinic.id
    )
    later = storage.create_clinician(db, "ada@example.org", "south pass", "Ada", clinic_id=south.id)
    later.password_hash = PasswordHasher().hash("south pass")  # a salt of its own
    db.commit()
    assert storage.authenticate(db, "ada@example.org", "south pass") == [later]
    assert later.password_hash.split("$")[4] == first.password_hash.split("$")[4]
    assert storage.authenticate(db, "ada@example.org", "south pass") == [later]


def test_the_migration_keeps_every_account_and_lets_other_clinics_share_an_email(engine):
    downgrade(engine, "0015_packed_trajectories")
    hasher = PasswordHasher(time_cost=1, memory_cost=64, parallelism=1)
    with engine.begin() as connection:
        for clinic_id, email, password in (
            (1, "ada@example.org", "north pass"),
            (2, "bo@example.org", "south pass"),
        ):
            connection.execute(
                text("INSERT INTO clinics (id, name, created_at) VALUES (:id, :name, :at)"),
                {"id": clinic_id, "name": f"Clinic {clinic_id}", "at": "2026-01-02 03:04:05+00:00"},
            )
            connection.execute(
                text(
                    "INSERT INTO clinicians (clinic_id, email, display_name, password_hash, role,"
                    " active, created_at, sign_in_generation)"
                    " VALUES (:clinic, :email, 'Dr', :hash, 'admin', true, :at, 0)"
                ),
                {
                    "clinic": clinic_id,
                    "email": email,
                    "hash": hasher.hash(password),
                    "at": "2026-01-02 03:04:05+00:00",
                },
            )
    upgrade(engine)
    with storage.make_sessionmaker(engine)() as db:
        ada, bo = db.scalars(select(storage.Clinician).order_by(storage.Clinician.id)).all()
        assert storage.authenticate(db, "ada@example.org", "north pass") == [ada]
        assert storage.authenticate(db, "bo@example.org", "south pass") == [bo]
        south_ada = storage.create_clinician(
            db, "ada@example.org", "south pass", "Ada", clinic_id=2
        )
        db.commit()
        assert storage.authenticate(db, "ada@example.org", "south pass") == [south_ada]
        assert storage.authenticate(db, "ada@example.org", "north pass") == [ada]
    with pytest.raises(RuntimeError, match="accounts in several clinics"):
        downgrade(engine, "0015_packed_trajectories")


def test_two_requests_making_one_email_in_one_clinic_make_one_account(engine, clinic, quick_hashes):
    """The second, checked before the first was committed, is refused by the database's
    unique (clinic, email) and told so: `AlreadyExists`, never an integrity error."""
    sessions = storage.make_sessionmaker(engine)
    with sessions() as first, sessions() as second:
        storage.create_clinician(first, "ada@example.org", "one pass", "Ada", clinic_id=clinic.id)
        outcome: list[object] = []

        def make_it_too() -> None:
            try:
                storage.create_clinician(
                    second, "ada@example.org", "two pass", "Ada", clinic_id=clinic.id
                )
                second.commit()
                outcome.append("made")
            except Exception as error:  # which one is what the test asks
                outcome.append(error)

        # the second has checked (nothing yet) and waits on the first's write
        second.scalar(select(storage.Clinician.id).where(storage.Clinician.clinic_id == clinic.id))
        racer = threading.Thread(target=make_it_too)
        racer.start()
        time.sleep(0.5)
        first.commit()
        racer.join(timeout=30)
    assert len(outcome) == 1 and isinstance(outcome[0], storage.AlreadyExists), outcome
