"""Fixtures for the service: the app in-process on a real SQLite file, signed-in clients."""

import os
import re
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

import storage
from backend.app import create_app
from backend.local.localserver import LocalServer, synergyfit_command
from backend.settings import Settings

ADMIN_EMAIL = "admin@clinic.example"
ADMIN_PASSWORD = "correct horse battery"


@pytest.fixture
def settings(tmp_path) -> Settings:
    return Settings(
        database_url=f"sqlite:///{tmp_path / 'synergyfit.db'}",
        data_dir=tmp_path,
        admin_email=ADMIN_EMAIL,
        admin_password=ADMIN_PASSWORD,
        secret_key="test-signing-key-of-enough-length-for-hs256",
    )


@pytest.fixture(params=["sqlite", "postgresql"])
def any_database(request, settings) -> Settings:
    """`settings` on a fresh SQLite file, then on a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return settings
    url = request.getfixturevalue("postgres_server").create_database()
    return settings.model_copy(update={"database_url": url})


@pytest.fixture
def client(settings) -> Iterator[TestClient]:
    """The app with its real lifespan (migrations, runner) on a fresh SQLite file."""
    with TestClient(create_app(settings)) as client:
        yield client


def sign_in(client: TestClient, email: str = ADMIN_EMAIL, password: str = ADMIN_PASSWORD) -> dict:
    response = client.post("/api/auth/token", data={"username": email, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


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


# --- a real `synergyfit serve` process and the reference device (end-to-end and crash tests) ---


@pytest.fixture
def live_server(tmp_path) -> Iterator[LocalServer]:
    """`synergyfit serve` as its own process on a free loopback port, with a fresh SQLite file
    in `tmp_path` and the first admin (`ADMIN_EMAIL`) from the environment; stopped (killed if
    it hangs) at the end."""
    server = LocalServer(tmp_path).start()
    try:
        yield server
    finally:
        server.stop(timeout_s=10)


@pytest.fixture
def two_servers(tmp_path, postgres_server) -> Iterator[list[LocalServer]]:
    """Two `synergyfit serve` processes over one fresh PostgreSQL database."""
    url = postgres_server.create_database()
    servers = [LocalServer(tmp_path, database_url=url, name=f"server-{k}") for k in (0, 1)]
    try:
        for server in servers:  # one after the other: the first makes the signing key
            server.start(timeout_s=180)
        yield servers
    finally:
        for server in servers:
            server.stop(timeout_s=10)


def device_command(server: LocalServer, session_id: int, *options: str) -> list[str]:
    """`synergyfit device` against `server`; give the token in $SYNERGYFIT_DEVICE_TOKEN."""
    return [
        *synergyfit_command(),
        "device",
        "--url",
        server.url,
        "--session",
        str(session_id),
        *options,
    ]


def device_env(token: str) -> dict[str, str]:
    return {**os.environ, "SYNERGYFIT_DEVICE_TOKEN": token}


REACH_LINE = re.compile(r"^\s*(\d+)  θ = (\S+)  J = \s*(\S+)$")


def reach_lines(stdout: str) -> list[tuple[int, float, float]]:
    """(iteration, θ, score) of each reach line the device printed."""
    found = (REACH_LINE.match(line) for line in stdout.splitlines())
    return [(int(m[1]), float(m[2]), float(m[3])) for m in found if m]
