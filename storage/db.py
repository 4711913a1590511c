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

PostgreSQL's defaults (`fsync=on`, `synchronous_commit=on`) are already durable at commit.
"""

import json
from functools import partial
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

DEFAULT_DATABASE_URL = "sqlite:///./data/synergyfit.db"
SQLITE_BUSY_TIMEOUT_MS = 10_000


def make_engine(url: str | URL = DEFAULT_DATABASE_URL, **kwargs: Any) -> Engine:
    """An engine for `url`; creates a SQLite file's folder, picks psycopg 3 for PostgreSQL."""
    url = make_url(url)
    if url.drivername == "postgresql":
        # SQLAlchemy's default PostgreSQL driver is psycopg2; we ship psycopg 3.
        url = url.set(drivername="postgresql+psycopg")
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    # NaN is not JSON: refuse it at write time rather than store a row PostgreSQL rejects and
    # SQLite keeps as text that no strict reader can parse.
    engine = create_engine(url, json_serializer=partial(json.dumps, allow_nan=False), **kwargs)
    if url.get_backend_name() == "sqlite":
        event.listen(engine, "connect", _configure_sqlite)
    return engine


def _configure_sqlite(dbapi_connection: Any, connection_record: Any) -> None:
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.execute("PRAGMA fullfsync=ON")
    finally:
        cursor.close()


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    """Sessions whose objects stay readable after commit (a route commits, then answers)."""
    return sessionmaker(engine, expire_on_commit=False)
