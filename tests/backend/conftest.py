"""Fixtures for the service: the app in-process on a real database, signed-in clients."""

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

import storage
from backend.app import create_app
from backend.local.localserver import LocalServer
from backend.settings import Settings
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, SECRET_KEY, sign_in


@pytest.fixture
def settings(tmp_path, fresh_database) -> Settings:
    """The service's settings on a fresh SQLite file at the newest migration."""
    return Settings(
        database_url=fresh_database("sqlite"),
        data_dir=tmp_path,
        admin_email=ADMIN_EMAIL,
        admin_password=ADMIN_PASSWORD,
        secret_key=SECRET_KEY,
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
