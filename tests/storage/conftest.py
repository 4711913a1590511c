"""Storage fixtures: a real, fresh database per test, on SQLite and on PostgreSQL.

PostgreSQL is a throw-away server started for the test session: `initdb` in a temp dir,
listening on loopback on a free port, one new database per test, stopped at the end. Its
binaries come from Debian's packages (`scripts/ensure-postgres.sh` installs them). When it
cannot start, its tests skip on a developer's machine but fail under CI=true.
"""

import itertools
import os
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from argon2 import PasswordHasher
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.orm import Session

import storage


def _pg_bindir() -> Path:
    versions = sorted(
        Path("/usr/lib/postgresql").glob("*/bin/initdb"), key=lambda p: int(p.parts[-3])
    )
    if versions:
        return versions[-1].parent
    initdb = shutil.which("initdb")
    if initdb is None:
        raise RuntimeError("no initdb: run scripts/ensure-postgres.sh")
    return Path(initdb).parent


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class PostgresServer:
    def __init__(self) -> None:
        self.bindir = _pg_bindir()
        # PostgreSQL refuses to run as root: as root, run it as the `postgres` user.
        self.as_owner = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        self.root = Path(tempfile.mkdtemp(prefix="synergyfit-pg-"))
        if self.as_owner:
            shutil.chown(self.root, "postgres", "postgres")
        self.data = self.root / "data"
        self.port = _free_port()
        self._names = itertools.count(1)
        self.admin: Engine | None = None

    def _run(self, *command: str | Path) -> None:
        done = subprocess.run(
            [*self.as_owner, *map(str, command)], capture_output=True, text=True, timeout=60
        )
        if done.returncode != 0:
            raise RuntimeError(f"{command[0]} failed: {done.stdout}{done.stderr}")

    def start(self) -> None:
        # --no-sync: a throw-away cluster need not be synced at creation; the server itself
        # keeps the default fsync=on, so commits are as durable as in production.
        self._run(
            self.bindir / "initdb", "-D", self.data, "-U", "postgres", "-A", "trust", "--no-sync"
        )
        options = f"-c listen_addresses=127.0.0.1 -p {self.port} -k {self.root}"
        log = self.root / "server.log"
        self._run(self.bindir / "pg_ctl", "-D", self.data, "-l", log, "-o", options, "-w", "start")
        self.admin = create_engine(self.url("postgres"), isolation_level="AUTOCOMMIT")

    def url(self, database: str) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def create_database(self) -> str:
        assert self.admin is not None
        name = f"test_{next(self._names)}"
        with self.admin.connect() as connection:
            connection.execute(text(f"CREATE DATABASE {name}"))
        return self.url(name)

    def stop(self) -> None:
        if self.admin is not None:
            self.admin.dispose()
        if (self.data / "postmaster.pid").exists():
            self._run(self.bindir / "pg_ctl", "-D", self.data, "-m", "immediate", "-w", "stop")
        shutil.rmtree(self.root, ignore_errors=True)


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    server = None
    try:
        server = PostgresServer()
        server.start()
    except Exception as error:
        if server is not None:
            server.stop()
        if os.environ.get("CI") == "true":
            pytest.fail(f"PostgreSQL could not be started: {error}", pytrace=False)
        pytest.skip(f"PostgreSQL could not be started: {error}")
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'synergyfit.db'}"
    return request.getfixturevalue("postgres_server").create_database()


@pytest.fixture
def engine(database_url: str) -> Iterator[Engine]:
    engine = storage.make_engine(database_url)
    storage.upgrade(engine)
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
def clinician(db: Session, password_hash: str) -> storage.Clinician:
    clinician = storage.Clinician(
        email="ada@example.org", display_name="Dr Ada", password_hash=password_hash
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
Reach = Callable[..., storage.Iteration]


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
            personalizer_kind="greybox",
            personalizer_settings={"dither_amplitude": 0.02},
            personalizer_state={"kind": "greybox", "step": 0},
            theta=1.0,
            theta_hat=1.0,
            planned_iterations=150,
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
    """Make a made-up but complete iteration row: `reach(session_id, index, **changes)`."""

    def make(session_id: int, index: int, **changes: object) -> storage.Iteration:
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
            "personalizer_state": {"kind": "greybox", "step": index},
            "task_state": {"x": [index, -index]},
        }
        return storage.Iteration(**(values | changes))

    return make
