"""A real `synergyfit serve` process on loopback, and a clinician's API client for it.

Used by `synergyfit loadtest` and the end-to-end tests: the server runs as its own process
(the command a clinic runs), on a free port of 127.0.0.1, with its own SQLite file and data
folder, so what is measured or tested is the product, not an in-process stand-in. `kill()`
is a crash (SIGKILL); `start()` again brings the same server back on the same port and file.
"""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Self

import httpx

ADMIN_EMAIL = "admin@clinic.example"
ADMIN_PASSWORD = "correct horse battery"


def synergyfit_command() -> list[str]:
    """The installed `synergyfit` command of this interpreter (`python -m backend` if absent)."""
    script = Path(sys.executable).with_name("synergyfit")
    return [str(script)] if script.exists() else [sys.executable, "-m", "backend"]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class LocalServer:
    """`synergyfit serve` on 127.0.0.1 with a SQLite file and data folder under `root`, or
    on `database_url` (several servers on one PostgreSQL database share `root`'s data folder,
    so they sign with the same key: start them one after the other)."""

    def __init__(
        self,
        root: Path,
        port: int | None = None,
        log_level: str = "WARNING",
        database_url: str | None = None,
        name: str = "server",
        settings: dict[str, str] | None = None,
    ) -> None:
        self.root = root
        self.port = port or free_port()
        self.viser_port = free_port()
        self.database_url = database_url or f"sqlite:///{root / 'synergyfit.db'}"
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = root / f"{name}.log"
        self.log_level = log_level
        self.settings = settings or {}
        """More settings, by name without the ``SYNERGYFIT_`` prefix."""
        self.process: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 180.0) -> Self:
        """Start the process and wait until /api/health answers."""
        env = {
            **os.environ,
            "SYNERGYFIT_ADMIN_EMAIL": ADMIN_EMAIL,
            "SYNERGYFIT_ADMIN_PASSWORD": ADMIN_PASSWORD,
            "SYNERGYFIT_DATA_DIR": str(self.root / "data"),
            "SYNERGYFIT_VISER_PORT": str(self.viser_port),
            "SYNERGYFIT_LOG_LEVEL": self.log_level,
            **{f"SYNERGYFIT_{name}": value for name, value in self.settings.items()},
        }
        command = [*synergyfit_command(), "serve", "--host", "127.0.0.1", "--port", str(self.port)]
        with self.log.open("ab") as log:
            self.process = subprocess.Popen(
                [*command, "--database-url", self.database_url],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"synergyfit serve exited:\n{self.log_tail()}")
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"synergyfit serve did not answer in {timeout_s} s:\n{self.log_tail()}")

    def kill(self) -> None:
        """A crash: SIGKILL, no shutdown code runs."""
        assert self.process is not None
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=10)

    def stop(self, timeout_s: float = 20.0) -> int | None:
        """A clean shutdown (SIGINT, as Ctrl-C); SIGKILL if it does not end in time."""
        if self.process is None or self.process.poll() is not None:
            return None if self.process is None else self.process.returncode
        self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(timeout=10)

    def log_tail(self, lines: int = 40) -> str:
        return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])

    def clinic(self) -> "Clinic":
        return Clinic(self.url)

    def api(self) -> httpx.Client:
        """An HTTP client signed in as the first admin."""
        return self.clinic().http


class Clinic:
    """The REST calls a clinician's dashboard makes, signed in as the first admin."""

    def __init__(self, url: str, email: str = ADMIN_EMAIL, password: str = ADMIN_PASSWORD) -> None:
        self.http = httpx.Client(base_url=url, timeout=30)
        token = self.call("POST", "/api/auth/token", data={"username": email, "password": password})
        self.http.headers["Authorization"] = f"Bearer {token['access_token']}"

    def call(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.http.request(method, path, **kwargs)
        if response.is_error:
            raise RuntimeError(f"{method} {path}: {response.status_code} {response.text}")
        return response.json()

    def connected_session(self, code: str, iterations: int, **settings: Any) -> tuple[int, str]:
        """A new patient with a started connected session: (session id, device token)."""
        patient = self.call("POST", "/api/patients", json={"code": code})
        body = {"task": "connected", "iterations": iterations, **settings}
        session = self.call("POST", f"/api/patients/{patient['id']}/sessions", json=body)
        self.call("POST", f"/api/sessions/{session['id']}/start")
        token = self.call("POST", f"/api/sessions/{session['id']}/device-token")["token"]
        return session["id"], token

    def session(self, session_id: int) -> dict[str, Any]:
        return self.call("GET", f"/api/sessions/{session_id}")

    def iterations(self, session_id: int) -> list[dict[str, Any]]:
        return self.call("GET", f"/api/sessions/{session_id}/iterations")

    def close(self) -> None:
        self.http.close()
