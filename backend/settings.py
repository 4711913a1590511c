"""Service settings: one `BaseSettings`, read from ``SYNERGYFIT_*`` environment variables."""

import os
import re
import secrets
from functools import cache
from pathlib import Path
from typing import Literal
from zoneinfo import ZoneInfo

from pydantic import PrivateAttr, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

import storage


class Settings(BaseSettings):
    """Every field is also the environment variable ``SYNERGYFIT_<FIELD>``."""

    model_config = SettingsConfigDict(env_prefix="SYNERGYFIT_")
    _signing_key: str | None = PrivateAttr(default=None)

    database_url: str = storage.DEFAULT_DATABASE_URL
    lock_timeout_s: float = storage.LOCK_TIMEOUT_S
    """How long a write waits for another writer's lock before the request gets a 503."""
    host: str = "127.0.0.1"
    port: int = 8000
    public_host: str | None = None
    """The host name clients reach this server by, in the addresses it hands out (the 3D
    view's); default: `host`, or ``localhost`` when that is every address. Never taken from a
    request's ``Host`` header, which any client may set."""
    viser_port: int = 8080
    admin_email: str | None = None
    """With `admin_password`: the first admin, created when there are no clinicians."""
    admin_password: SecretStr | None = None
    secret_key: SecretStr | None = None
    """Signs clinicians' bearer tokens; default: a random key kept in `data_dir`."""
    data_dir: Path = Path("./data")
    token_minutes: int = 8 * 60
    """How long a clinician's sign-in lasts (a clinic day)."""
    sign_in_attempts: int = 5
    """Failed sign-in attempts per email and client (or per account, from the browsers that
    signed it in before) within `sign_in_window_s` before a 429; a success does not clear
    them (`backend.api.security.SignInLimit`)."""
    sign_in_address_attempts: int = 50
    """Sign-in attempts per client address, every email together, from browsers that have
    not signed the account in before, within `sign_in_window_s` before a 429."""
    sign_in_window_s: float = 300.0
    demo: bool = False
    """Create a demo clinician, patient and running simulated session at start-up."""
    clinic_name: str = "SynergyFit clinic"
    """The name of the first clinic, made with the first admin (a migrated database's clinic
    is "Default clinic"; reports name the signed-in clinician's clinic)."""
    fhir_patient_system: str = "urn:synergyfit:patient-code"
    """The FHIR identifier system of patient codes: a URI the clinic owns (docs/fhir.md)."""
    clinic_timezone: str = "UTC"
    """An IANA zone (``Europe/Berlin``): the reports' times, and the dashboard's."""
    forwarded_allow_ips: str = ""
    """Comma-separated addresses of reverse proxies whose ``X-Forwarded-For`` and
    ``X-Forwarded-Proto`` are believed (uvicorn's ``--forwarded-allow-ips``); empty: none, the
    client is the peer address. The sign-in limit is keyed on that client."""
    password_workers: int = 1
    """Threads that hash passwords (argon2id: ~64 MiB and tens of ms of CPU each)."""
    password_queue: int = 16
    """Sign-ins that may wait for those threads; more at once get a 503 with Retry-After."""
    password_hash_profile: str = storage.DEFAULT_PASSWORD_PROFILE
    """The argon2id parameters new passwords are hashed with (`storage.PASSWORD_PROFILES`):
    ``rfc9106-low-memory`` (64 MiB and ~0.2 s of CPU a sign-in), or ``test`` (64 KiB, one pass:
    cheap, and no protection for a stolen hash), which only the test suite uses."""
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"] = "INFO"
    """The service's log level (any case)."""

    @field_validator("log_level", mode="before")
    @classmethod
    def _upper(cls, level: object) -> object:
        return level.upper() if isinstance(level, str) else level

    @field_validator("password_hash_profile")
    @classmethod
    def _known_profile(cls, name: str) -> str:
        if name not in storage.PASSWORD_PROFILES:
            raise ValueError(f"one of {', '.join(storage.PASSWORD_PROFILES)}")
        return name

    @field_validator("public_host")
    @classmethod
    def _a_host_name(cls, host: str | None) -> str | None:
        if host is not None and not re.fullmatch(r"[A-Za-z0-9.-]{1,253}|[0-9A-Fa-f:]{2,39}", host):
            raise ValueError("a host name or address, without scheme, port or path")
        return host

    @field_validator("clinic_timezone")
    @classmethod
    def _known_zone(cls, name: str) -> str:
        ZoneInfo(name)  # an unknown zone stops the start-up, with its name
        return name

    def reached_at(self) -> str:
        """The host of the addresses the service hands out (`public_host`)."""
        host = self.public_host or self.host
        if host in ("0.0.0.0", "::", ""):
            return "localhost"
        return f"[{host}]" if ":" in host else host

    def zone(self) -> ZoneInfo:
        return ZoneInfo(self.clinic_timezone)

    def signing_key(self) -> str:
        """The key tokens are signed with: `secret_key`, else the data folder's own (made
        0600 on first use). Read once, then kept: every signed-in request checks one."""
        if self._signing_key is None:
            self._signing_key = self._read_signing_key()
        return self._signing_key

    def _read_signing_key(self) -> str:
        if self.secret_key is not None:
            return self.secret_key.get_secret_value()
        path = self.data_dir / "secret_key"
        if not path.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
            # Created 0600, never readable by others even for an instant.
            descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(descriptor, "w") as file:
                file.write(secrets.token_urlsafe(48))
        return path.read_text().strip()


@cache
def get_settings() -> Settings:
    return Settings()
