"""Fixtures for the service: the app in-process on a real SQLite file, signed-in clients."""

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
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
