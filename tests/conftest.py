"""Fixtures shared by every test folder: fresh databases, the throw-away PostgreSQL server, and
real `synergyfit serve` processes.

A database at the newest migration is made once per test run (on SQLite a file, on PostgreSQL
a template database) and copied for each test that asks for one: a copy takes milliseconds
where migrating takes seconds. A test of the migrations themselves asks for an empty one.

PostgreSQL is started once for the run (`backend.local.localpostgres`); when it cannot start,
its tests skip on a developer's machine and fail under CI=true (`helpers.missing`).

Passwords are hashed with the cheap ``test`` profile everywhere in the run, in-process and in
the `synergyfit serve` and command-line processes (which inherit the environment): the real
one costs ~0.2 s of CPU a sign-in, and hundreds of tests sign in. The tests of the product's
default profile, and of what a sign-in costs, choose their profile themselves.
"""

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import storage
from backend.local.localpostgres import PostgresServer
from backend.local.localserver import LocalServer
from tests.helpers import CLINIC_ZONE, SECRET_KEY, missing, sqlite_copy

os.environ["SYNERGYFIT_PASSWORD_HASH_PROFILE"] = "test"
storage.use_password_profile("test")


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    server = None
    try:
        server = PostgresServer()
        server.start()
    except Exception as error:
        if server is not None:
            server.stop()
        missing(f"PostgreSQL could not be started: {error}")
    yield server
    server.stop()


def _migrate(url: str) -> None:
    engine = storage.make_engine(url)
    try:
        storage.upgrade(engine)
    finally:
        engine.dispose()


@pytest.fixture(scope="session")
def migrated_sqlite(tmp_path_factory) -> Path:
    """A SQLite file at the newest migration, to copy."""
    path = tmp_path_factory.mktemp("template") / "synergyfit.db"
    _migrate(f"sqlite:///{path}")
    return path


@pytest.fixture(scope="session")
def migrated_postgres(postgres_server) -> str:
    """The name of a PostgreSQL database at the newest migration, to copy."""
    url = postgres_server.create_database()
    _migrate(url)
    return url.rsplit("/", 1)[1]


@pytest.fixture
def fresh_database(request, tmp_path) -> Callable[..., str]:
    """`fresh_database(kind, migrated=True)`: the URL of a new database of this test, on
    "sqlite" (a file in `tmp_path`) or "postgresql", at the newest migration or empty."""

    def make(kind: str, migrated: bool = True) -> str:
        if kind == "sqlite":
            if not migrated:
                return f"sqlite:///{tmp_path / 'synergyfit.db'}"
            return sqlite_copy(request.getfixturevalue("migrated_sqlite"), tmp_path)
        template = request.getfixturevalue("migrated_postgres") if migrated else None
        return request.getfixturevalue("postgres_server").create_database(template)

    return make


# --- real `synergyfit serve` processes ---------------------------------------------------


@pytest.fixture
def live_server(tmp_path, migrated_sqlite) -> Iterator[LocalServer]:
    """A `synergyfit serve` of its own for one test (one it may kill, restart or fill), on a
    free loopback port with a fresh SQLite file in `tmp_path` and the first admin
    (`helpers.ADMIN_EMAIL`); stopped (killed if it hangs) at the end."""
    sqlite_copy(migrated_sqlite, tmp_path)
    server = LocalServer(tmp_path).start()
    try:
        yield server
    finally:
        server.stop(timeout_s=10)


@pytest.fixture(scope="session")
def server(tmp_path_factory, migrated_sqlite) -> Iterator[LocalServer]:
    """One `synergyfit serve` for every test that only adds to its records (each its own
    patients): the dashboard's tests, the REST tests of a real process. Its clinic is in
    `CLINIC_ZONE` and it signs with `helpers.SECRET_KEY`."""
    root = tmp_path_factory.mktemp("server")
    sqlite_copy(migrated_sqlite, root)
    settings = {"SECRET_KEY": SECRET_KEY, "CLINIC_TIMEZONE": CLINIC_ZONE}
    server = LocalServer(root, settings=settings).start()
    try:
        yield server
    finally:
        server.stop(timeout_s=10)
