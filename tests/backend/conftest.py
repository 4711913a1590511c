"""Fixtures for the service: the app in-process on a real database, signed-in clients."""

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

import storage
from backend.app import bootstrap_admin, create_app
from backend.local.localserver import LocalServer
from backend.settings import Settings
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, SECRET_KEY, sign_in, sqlite_copy

FIRST_ADMIN = {"admin_email": ADMIN_EMAIL, "admin_password": ADMIN_PASSWORD}


@pytest.fixture(scope="session")
def admin_sqlite(tmp_path_factory, migrated_sqlite) -> Path:
    """A copy of the root conftest's `migrated_sqlite` with the first admin
    (`helpers.ADMIN_EMAIL`) made as the app's start-up makes it: an app on a copy of it starts
    without hashing the admin's password (argon2: tens of milliseconds of CPU, once per app).
    The real `synergyfit serve` processes start on `migrated_sqlite` and make it themselves."""
    folder = tmp_path_factory.mktemp("admin")
    url = sqlite_copy(migrated_sqlite, folder)
    engine = storage.make_engine(url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            bootstrap_admin(db, Settings(database_url=url, **FIRST_ADMIN))
    finally:
        engine.dispose()
    return folder / "synergyfit.db"


@pytest.fixture
def settings(tmp_path, admin_sqlite) -> Settings:
    """The service's settings on a fresh SQLite file at the newest migration, with the first
    admin of these settings already made (`admin_sqlite`)."""
    return Settings(
        database_url=sqlite_copy(admin_sqlite, tmp_path),
        data_dir=tmp_path,
        secret_key=SECRET_KEY,
        **FIRST_ADMIN,
    )


@pytest.fixture(params=["sqlite", "postgresql"])
def any_database(request, settings, fresh_database) -> Settings:
    """`settings` on a fresh SQLite file, then on a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return settings
    return settings.model_copy(update={"database_url": fresh_database("postgresql")})


@pytest.fixture
def client(settings) -> Iterator[TestClient]:
    """The app with its real lifespan (migrations, runner) on a fresh SQLite file."""
    with TestClient(create_app(settings)) as client:
        yield client


@pytest.fixture
def auth(client) -> dict:
    """Headers of the signed-in first admin."""
    return sign_in(client)


@pytest.fixture
def patient(client, auth) -> dict:
    response = client.post(
        "/api/patients", json={"code": "P-001", "upper_arm_cm": 30, "forearm_cm": 36}, headers=auth
    )
    assert response.status_code == 201, response.text
    return response.json()


@pytest.fixture
def db(client, settings):
    """A database session on the app's SQLite file, to read what the routes stored."""
    engine = storage.make_engine(settings.database_url)
    with storage.make_sessionmaker(engine)() as session:
        yield session
    engine.dispose()


@pytest.fixture
def two_servers(tmp_path, fresh_database) -> Iterator[list[LocalServer]]:
    """Two `synergyfit serve` processes over one fresh PostgreSQL database."""
    url = fresh_database("postgresql")
    servers = [LocalServer(tmp_path, database_url=url, name=f"server-{k}") for k in (0, 1)]
    try:
        for server in servers:  # one after the other: the first makes the signing key
            server.start(timeout_s=180)
        yield servers
    finally:
        for server in servers:
            server.stop(timeout_s=10)
