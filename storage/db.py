"""Engines and sessions: SQLite by default, PostgreSQL by changing the URL.

Durability on SQLite (set on every new connection, see `_configure_sqlite`):

- `journal_mode=WAL`: readers (the dashboard) never block the writer (a session runner),
  and a commit is one append to the write-ahead log.
- `synchronous=FULL`: the WAL is fsync'ed at every commit, so a commit that returned survives
  a process kill *and* a power cut. With WAL, `NORMAL` only syncs at checkpoints: it survives a
  process kill but the last commits can vanish on power loss, and a commit is what we tell a
  device ("iteration i is stored, here is the next θ"). One fsync per reach is cheap next to a
  reach that takes seconds.
- `fullfsync=ON`: on macOS `fsync` does not flush the drive's cache; this makes it. A no-op
  elsewhere.
- `foreign_keys=ON`: SQLite ignores foreign keys unless asked, per connection.
- `busy_timeout`: a writer waits for another writer's commit instead of failing at once.

PostgreSQL's defaults (`fsync=on`, `synchronous_commit=on`) are already durable at commit;
its `lock_timeout` is set like SQLite's busy timeout, so a write blocked by a lock fails after
`lock_timeout_s` (the service answers 503, try again) instead of waiting for ever.
"""

import json
import os
from functools import partial
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

DEFAULT_DATABASE_URL = "sqlite:///./data/synergyfit.db"
LOCK_TIMEOUT_S = 10.0
stored_json = partial(json.dumps, allow_nan=False)
"""A JSON column's value as the engine stores it: NaN is not JSON, refused at write time rather
than stored as a row PostgreSQL rejects and SQLite keeps as text no strict reader can parse."""
POOL_SIZE = 20
"""Connections a process keeps open: as many as its requests use at once under load (the
server's worker threads), so that a busy server reuses them. With SQLAlchemy's default of 5,
every request beyond the fifth at a time opened a new connection and closed it after: on
SQLite a file opened and configured again for each reach, on PostgreSQL a new server process."""


def make_engine(
    url: str | URL = DEFAULT_DATABASE_URL, lock_timeout_s: float = LOCK_TIMEOUT_S, **kwargs: Any
) -> Engine:
    """An engine for `url`; creates a SQLite file's folder, picks psycopg 3 for PostgreSQL.
    A write waits at most `lock_timeout_s` for another's lock, then fails (OperationalError)."""
    url = make_url(url)
    if url.drivername == "postgresql":
        # SQLAlchemy's default PostgreSQL driver is psycopg2; we ship psycopg 3.
        url = url.set(drivername="postgresql+psycopg")
    if url.get_backend_name() == "postgresql":
        timeout = f"-c lock_timeout={round(lock_timeout_s * 1000)}"
        kwargs["connect_args"] = {"options": timeout, **kwargs.get("connect_args", {})}
    in_memory = url.get_backend_name() == "sqlite" and url.database in (None, "", ":memory:")
    if url.get_backend_name() == "sqlite" and not in_memory:
        _create_private(Path(url.database))
    if not in_memory:  # an in-memory SQLite is one connection, not a pool
        kwargs.setdefault("pool_size", POOL_SIZE)
        kwargs.setdefault("max_overflow", POOL_SIZE)
    engine = create_engine(url, json_serializer=stored_json, **kwargs)
    if url.get_backend_name() == "sqlite":
        event.listen(engine, "connect", partial(_configure_sqlite, round(lock_timeout_s * 1000)))
    return engine


def _create_private(database: Path) -> None:
    """Patient data: a new SQLite file is made 0600 in a 0700 folder (SQLite gives its WAL
    and shared-memory files the database file's permissions)."""
    database.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not database.exists():
        os.close(os.open(database, os.O_WRONLY | os.O_CREAT, 0o600))


def _configure_sqlite(busy_timeout_ms: int, dbapi_connection: Any, connection_record: Any) -> None:
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute(f"PRAGMA busy_timeout={busy_timeout_ms}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.execute("PRAGMA fullfsync=ON")
    finally:
        cursor.close()


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after commit (a route commits, then answers)."""
    return sessionmaker(engine, expire_on_commit=False)
