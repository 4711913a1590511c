"""Engine set-up: SQLite's durability pragmas, the PostgreSQL driver, JSON without NaN."""

import math
import subprocess
import sys

import pytest
from sqlalchemy import text
from sqlalchemy.exc import StatementError

import storage


def pragma(engine, name: str) -> object:
    with engine.connect() as connection:
        return connection.execute(text(f"PRAGMA {name}")).scalar()


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_every_sqlite_connection_is_durable_and_checks_foreign_keys(engine):
    assert pragma(engine, "journal_mode") == "wal"
    assert pragma(engine, "synchronous") == 2  # FULL: fsync the WAL at every commit
    assert pragma(engine, "foreign_keys") == 1
    assert pragma(engine, "busy_timeout") == storage.db.LOCK_TIMEOUT_S * 1000


def test_a_busy_process_keeps_its_connections_open_for_the_next_requests(engine):
    """As many at once as the server's worker threads use are kept open when returned: the
    next request reuses one instead of opening (SQLite: a file configured again; PostgreSQL:
    a new server process)."""
    at_once = storage.db.POOL_SIZE
    connections = [engine.connect() for _ in range(at_once)]
    opened = {id(c.connection.dbapi_connection) for c in connections}
    for connection in connections:
        connection.close()
    assert engine.pool.checkedin() == at_once
    again = [engine.connect() for _ in range(at_once)]
    assert {id(c.connection.dbapi_connection) for c in again} == opened
    for connection in again:
        connection.close()


def test_a_sqlite_file_gets_its_folder(tmp_path):
    engine = storage.make_engine(f"sqlite:///{tmp_path / 'new' / 'folder' / 'x.db'}")
    try:
        storage.upgrade(engine)
    finally:
        engine.dispose()
    assert (tmp_path / "new" / "folder" / "x.db").is_file()


def test_a_plain_postgresql_url_uses_psycopg_3():
    engine = storage.make_engine("postgresql://someone@localhost/synergyfit")
    assert engine.url.drivername == "postgresql+psycopg"


def test_json_refuses_nan_instead_of_storing_what_postgresql_rejects(db, new_session):
    session = new_session()
    session.personalizer_state = {"kind": "greybox", "x": math.nan}
    with pytest.raises((ValueError, StatementError), match="not JSON compliant"):
        db.commit()


def test_storage_imports_neither_the_personalizer_nor_the_web_layer():
    # Arrows point one way: backend -> storage. A fresh interpreter shows what storage pulls in.
    probe = (
        "import sys, storage; loaded = {m.split('.')[0] for m in sys.modules};"
        "print(sorted(loaded & {'personalizer', 'backend', 'fastapi'}))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
