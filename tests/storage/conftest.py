"""Storage fixtures: a real, fresh database per test, on SQLite and on PostgreSQL, at the
newest migration (`database_url`) or empty (`empty_database_url`, for the migrations' tests).

Both are made by the root conftest's `fresh_database`; PostgreSQL is the throw-away server
of the test run.
"""

from collections.abc import Callable, Iterator

import pytest
from argon2 import PasswordHasher
from sqlalchemy import Engine
from sqlalchemy.orm import Session

import storage


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, fresh_database: Callable[..., str]) -> str:
    return fresh_database(request.param)


@pytest.fixture(params=["sqlite", "postgresql"])
def empty_database_url(request: pytest.FixtureRequest, fresh_database: Callable[..., str]) -> str:
    return fresh_database(request.param, migrated=False)


@pytest.fixture
def engine(database_url: str) -> Iterator[Engine]:
    engine = storage.make_engine(database_url)
    yield engine
    engine.dispose()


@pytest.fixture
def db(engine: Engine) -> Iterator[Session]:
    with storage.make_sessionmaker(engine)() as session:
        yield session


@pytest.fixture(scope="session")
def password_hash() -> str:
    """One argon2 hash for the whole run: each one takes about half a second."""
    return PasswordHasher().hash("correct horse")


@pytest.fixture
def quick_hashes(monkeypatch: pytest.MonkeyPatch) -> None:
    """The suite's cheap argon2 profile, whatever a test before this one put to use: the real
    one takes about a quarter of a second per hash."""
    monkeypatch.setattr(storage.clinicians, "_hasher", storage.clinicians._hasher)
    storage.use_password_profile("test")


@pytest.fixture
def clinic(db: Session) -> storage.Clinic:
    clinic = storage.create_clinic(db, "North clinic")
    db.commit()
    return clinic


@pytest.fixture
def clinician(db: Session, clinic: storage.Clinic, password_hash: str) -> storage.Clinician:
    clinician = storage.Clinician(
        email="ada@example.org",
        display_name="Dr Ada",
        password_hash=password_hash,
        clinic_id=clinic.id,
    )
    db.add(clinician)
    db.commit()
    return clinician


@pytest.fixture
def patient(db: Session, clinician: storage.Clinician) -> storage.Patient:
    patient = storage.create_patient(db, "P-001", clinician.id, side=storage.Side.right)
    db.commit()
    return patient


NewSession = Callable[..., storage.FittingSession]
Reach = Callable[..., dict[str, object]]


@pytest.fixture
def new_session(db: Session, patient: storage.Patient, clinician: storage.Clinician) -> NewSession:
    """Make (and flush, not commit) a simulated session for `patient` (or the patient with
    the given id), in state `created`."""

    def make(patient_id: int | None = None) -> storage.FittingSession:
        return storage.create_session(
            db,
            patient.id if patient_id is None else patient_id,
            clinician.id,
            task_kind=storage.TaskKind.simulated,
            tuning="greybox",
            personalizer_settings={"dither_amplitude": 0.02},
            personalizer_state={"kind": "greybox", "step": 0},
            theta=1.0,
            theta_hat=1.0,
            planned_iterations=150,
            safe_range=(0.8, 2.4, 0.1),
            seed=3,
            subject={"name": "A"},
            task_state={"x": [0.0, 0.0]},
        )

    return make


@pytest.fixture
def running_session(db: Session, new_session: NewSession) -> storage.FittingSession:
    session = new_session()
    storage.start_session(db, session.id)
    db.commit()
    return session


@pytest.fixture
def reach() -> Reach:
    """Make a made-up but complete iteration row's values: `reach(session_id, index, **changes)`."""

    def make(session_id: int, index: int, **changes: object) -> dict[str, object]:
        values: dict[str, object] = {
            "session_id": session_id,
            "index": index,
            "theta": 1.0 + index / 1000,
            "theta_hat": 1.0 + index / 2000,
            "score": 100.0 + index,
            "filtered_score": 0.5,
            "gradient": 0.1,
            "curvature": -2.0,
            "mode": "gradient",
        }
        return values | changes

    return make
