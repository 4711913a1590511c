"""The argon2id parameters passwords are hashed with: RFC 9106's low-memory profile unless the
settings say otherwise (the test suite's cheap profile must never become the product's)."""

import argon2
import pytest
from argon2 import extract_parameters, profiles
from pydantic import ValidationError

import storage
from backend.settings import Settings
from tests.helpers import sign_in

DR = {"email": "dr@clinic.example", "password": "a long passphrase", "display_name": "Dr"}


def test_the_product_hashes_with_rfc_9106s_low_memory_profile_unless_told(monkeypatch):
    monkeypatch.delenv("SYNERGYFIT_PASSWORD_HASH_PROFILE")
    profile = Settings().password_hash_profile
    assert profile == "rfc9106-low-memory"
    assert storage.PASSWORD_PROFILES[profile] == profiles.RFC_9106_LOW_MEMORY
    monkeypatch.setenv("SYNERGYFIT_PASSWORD_HASH_PROFILE", "cheapest")
    with pytest.raises(ValidationError, match="rfc9106-low-memory, test"):
        Settings()


@pytest.fixture
def settings(settings, monkeypatch) -> Settings:
    """The app's settings with the product's default profile (the app puts it to use for the
    whole process: the suite's own is back after the test)."""
    monkeypatch.setattr(storage.clinicians, "_hasher", storage.clinicians._hasher)
    return settings.model_copy(update={"password_hash_profile": "rfc9106-low-memory"})


@pytest.fixture
def memory_costs(monkeypatch) -> list[int]:
    """The memory cost (KiB) of each argon2 hash computed, in order."""
    costs = []
    real = argon2._password_hasher.hash_secret

    def recorded(**kwargs):
        costs.append(kwargs["memory_cost"])
        return real(**kwargs)

    monkeypatch.setattr(argon2._password_hasher, "hash_secret", recorded)
    return costs


def test_the_app_hashes_new_passwords_and_unknown_emails_with_its_settings_profile(
    client, db, memory_costs
):
    """The first admin's hash was made with the suite's cheap profile: signing in checks it
    with its own parameters and remakes it with the app's; a new account and an unknown
    email's sign-in cost one hash each with the app's."""
    low_memory = profiles.RFC_9106_LOW_MEMORY.memory_cost
    auth = sign_in(client)
    assert memory_costs == [storage.PASSWORD_PROFILES["test"].memory_cost, low_memory]
    assert client.post("/api/clinicians", json=DR, headers=auth).status_code == 201
    form = {"username": "nobody@clinic.example", "password": "a guess"}
    assert client.post("/api/auth/token", data=form).status_code == 401
    assert memory_costs[2:] == [low_memory, low_memory]
    hashes = [account.password_hash for account in storage.list_clinicians(db)]
    assert [extract_parameters(h) for h in hashes] == [profiles.RFC_9106_LOW_MEMORY] * 2


def test_a_service_on_another_profile_says_so_when_it_starts(settings, caplog):
    from fastapi.testclient import TestClient

    from backend.app import create_app

    cheap = settings.model_copy(update={"password_hash_profile": "test"})
    with caplog.at_level("WARNING", logger="backend.app"), TestClient(create_app(cheap)):
        pass
    assert "hashed with the 'test' profile, which does not protect a stolen hash" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger="backend.app"), TestClient(create_app(settings)):
        pass
    assert "profile" not in caplog.text
