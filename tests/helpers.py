"""What the tests share: the first admin's sign-in, waiting for a condition, requiring a tool,
and the few set-ups many tests make (a connected session, every row of a database, the
reference device's command line, a PDF's text).

Fixtures (servers, databases, the browser) are in the conftest files; this module holds the
plain functions they and the tests call, so no test module imports another.
"""

import os
import re
import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import pytest
from sqlalchemy import select

import storage
from backend.local.localserver import ADMIN_EMAIL, ADMIN_PASSWORD, LocalServer, synergyfit_command
from storage.models import Base

__all__ = ["ADMIN_EMAIL", "ADMIN_PASSWORD", "SECRET_KEY"]

SECRET_KEY = "test-signing-key-of-enough-length-for-hs256"
"""The key the tests' servers sign tokens with, so a test can forge an expired one."""

CLINIC_ZONE = "Europe/Berlin"
"""The clinic time zone of the shared server (not UTC, so the dashboard's times are checked)."""

T = TypeVar("T")


def missing(what: str) -> None:
    """Skip a test whose tool or privilege is missing on a developer's machine; under
    CI=true, where everything must be installed, fail it."""
    if os.environ.get("CI") == "true":
        pytest.fail(what, pytrace=False)
    pytest.skip(what)


def require(tool: str, install: str) -> str:
    """The path of `tool` (a command on PATH, or an absolute path); `missing` if absent.
    `install` says how to get it."""
    path = tool if Path(tool).is_absolute() and Path(tool).exists() else shutil.which(tool)
    if path is None:
        missing(f"{tool} is missing: {install}")
    return path


def poll_until(
    probe: Callable[[], T], timeout_s: float = 30, what: str = "", every_s: float = 0.05
) -> T:
    """The first truthy answer of `probe()`, asked every `every_s` seconds for at most
    `timeout_s`; an AssertionError naming `what` and the last answer otherwise."""
    deadline = time.monotonic() + timeout_s
    while True:
        answer = probe()
        if answer:
            return answer
        if time.monotonic() > deadline:
            raise AssertionError(f"{what or probe} not so after {timeout_s} s: {answer!r}")
        time.sleep(every_s)


def sqlite_copy(template: Path, folder: Path) -> str:
    """The URL of a copy of the SQLite file `template` in `folder`, as ``synergyfit.db`` (where
    a `LocalServer` of `folder` keeps its database)."""
    path = folder / "synergyfit.db"
    shutil.copyfile(template, path)
    return f"sqlite:///{path}"


def sign_in(client: Any, email: str = ADMIN_EMAIL, password: str = ADMIN_PASSWORD) -> dict:
    """The bearer header of `email` signed in through `client` (a TestClient or httpx)."""
    response = client.post("/api/auth/token", data={"username": email, "password": password})
    assert response.status_code == 200, response.text
    return {"Authorization": f"Bearer {response.json()['access_token']}"}


def session_in(client: Any, auth: dict, session_id: int, *states: str, timeout_s=30) -> dict:
    """The session once its state is one of `states`."""

    def read() -> dict | None:
        session = client.get(f"/api/sessions/{session_id}", headers=auth).json()
        return session if session["state"] in states else None

    return poll_until(read, timeout_s, f"session {session_id} in {states}")


def connected_session(client: Any, auth: dict, patient: dict, iterations=20) -> tuple[int, dict]:
    """A started connected session of `patient` and its device's headers."""
    body = {"task": "connected", "iterations": iterations}
    session = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert session.status_code == 201, session.text
    session_id = session.json()["id"]
    assert client.post(f"/api/sessions/{session_id}/start", headers=auth).status_code == 200
    token = client.post(f"/api/sessions/{session_id}/device-token", headers=auth).json()["token"]
    return session_id, {"Authorization": f"Bearer {token}"}


def rows(database_url: str) -> dict[str, list[tuple]]:
    """Every row of every table, sorted: to show that a refusal changed nothing."""
    engine = storage.make_engine(database_url)
    try:
        with engine.connect() as connection:
            return {
                table.name: sorted(map(tuple, connection.execute(select(table))), key=repr)
                for table in Base.metadata.sorted_tables
            }
    finally:
        engine.dispose()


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


POPPLER = "bash scripts/ensure-poppler.sh installs poppler-utils"


def pdf_text(pdf: bytes, folder: Path, pages: tuple[int, int] | None = None) -> str:
    """The text of a PDF, or of its pages `pages` (first, last; numbered from 1)."""
    path = folder / "report.pdf"
    path.write_bytes(pdf)
    only = ["-f", str(pages[0]), "-l", str(pages[1])] if pages else []
    return subprocess.run(
        [require("pdftotext", POPPLER), "-layout", *only, str(path), "-"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout


SIMULATED = {
    "task": "simulated",
    "subject": "A",
    "seed": 1,
    "speed": 1000,
    "iterations": 60,
    "stop_when_confident": False,
}
"""A simulated session of 60 reaches of subject A at full speed, run to its planned end."""


def create_session(client: Any, auth: dict, patient: dict, body: dict) -> int:
    response = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth)
    assert response.status_code == 201, response.text
    return response.json()["id"]


def finished_connected(client: Any, auth: dict, patient: dict, reaches: int = 8) -> dict:
    """A connected session of a few scored reaches over REST, all at one score, run to its end:
    its result cannot have converged. `client` is a TestClient or httpx (with `auth` empty
    when the client signs its own requests)."""
    session_id = create_session(client, auth, patient, {"task": "connected", "iterations": reaches})
    client.post(f"/api/sessions/{session_id}/start", headers=auth)
    token = client.post(f"/api/sessions/{session_id}/device-token", headers=auth).json()["token"]
    for index in range(1, reaches + 1):
        reach = {"iteration": index, "end_error_cm": 0.6, "reach_time_s": 1.0}
        answer = client.post(
            f"/api/sessions/{session_id}/reaches",
            json=reach,
            headers={"Authorization": f"Bearer {token}"},
        )
        assert answer.status_code == 200, answer.text
    session = client.get(f"/api/sessions/{session_id}", headers=auth).json()
    assert session["state"] == "finished" and session["result"]["verdict"] != "converged"
    return session


def session_action(client: Any, auth: dict, session: dict, action: str, **body: Any) -> Any:
    """POST /api/sessions/{id}/{action} with `body`; the response."""
    return client.post(f"/api/sessions/{session['id']}/{action}", json=body, headers=auth)
