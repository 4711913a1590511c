"""A throw-away PostgreSQL server on loopback, for `synergyfit loadtest` and the tests.

`initdb` in a temporary folder, listening on 127.0.0.1 on a free port, one new database per
`create_database()`, stopped and deleted by `stop()`. Its binaries come from Debian's
packages (`scripts/ensure-postgres.sh` installs them). The server keeps PostgreSQL's durable
defaults (`fsync=on`, `synchronous_commit=on`): what is measured or tested on it commits as
in production.
"""

import itertools
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from sqlalchemy import Engine, create_engine, text

from backend.local.localserver import free_port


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


class PostgresServer:
    """Start with `start()`; `url(name)` of a database, `create_database()` a fresh one."""

    def __init__(self) -> None:
        self.bindir = _pg_bindir()
        # PostgreSQL refuses to run as root: as root, run it as the `postgres` user.
        self.as_owner = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        self.root = Path(tempfile.mkdtemp(prefix="synergyfit-pg-"))
        if self.as_owner:
            shutil.chown(self.root, "postgres", "postgres")
        self.data = self.root / "data"
        self.port = free_port()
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

    @property
    def pid(self) -> int:
        """The postmaster's process id: the server's backends are its children."""
        return int((self.data / "postmaster.pid").read_text().split()[0])

    def url(self, database: str) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def create_database(self, template: str | None = None) -> str:
        """A new database, empty or a copy of the database `template` (which nobody may be
        connected to meanwhile)."""
        assert self.admin is not None
        name = f"test_{next(self._names)}"
        copy = f" TEMPLATE {template}" if template else ""
        with self.admin.connect() as connection:
            connection.execute(text(f"CREATE DATABASE {name}{copy}"))
        return self.url(name)

    def stop(self) -> None:
        if self.admin is not None:
            self.admin.dispose()
        if (self.data / "postmaster.pid").exists():
            self._run(self.bindir / "pg_ctl", "-D", self.data, "-m", "immediate", "-w", "stop")
        shutil.rmtree(self.root, ignore_errors=True)
