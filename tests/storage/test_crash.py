"""Crash: a writer killed with SIGKILL at random moments loses no iteration it acknowledged."""

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from sqlalchemy import Engine, text

import storage

WRITER = Path(__file__).with_name("crash_writer.py")
KILLS = 6


def kill_at_random(url: str, session_id: int, rng: random.Random) -> list[int]:
    """Run the writer, SIGKILL it after a random delay, return the indices it acknowledged."""
    child = subprocess.Popen(
        [sys.executable, str(WRITER), url, str(session_id)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None
        ready = child.stdout.readline()
        assert ready == "ready\n", child.stderr.read() if child.stderr else ready
        time.sleep(rng.uniform(0.02, 0.4))
        child.send_signal(signal.SIGKILL)
        out, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL, err
    # Only whole lines: a line is written in one write(2), so a kill cannot split it, but
    # be strict about what counts as "reported".
    return [int(line) for line in out.splitlines(keepends=True) if line.endswith("\n")]


def check_integrity(engine: Engine) -> None:
    with engine.connect() as connection:
        if connection.dialect.name == "sqlite":
            assert connection.execute(text("PRAGMA integrity_check")).scalars().all() == ["ok"]
            assert connection.execute(text("PRAGMA foreign_key_check")).all() == []
            return
        # PostgreSQL's counterpart: amcheck verifies every B-tree index against its table
        # and every table's heap pages (it raises or returns rows on corruption).
        connection.execute(text("CREATE EXTENSION IF NOT EXISTS amcheck"))
        indexes = connection.execute(
            text(
                "SELECT bt_index_check(index => c.oid, heapallindexed => true) FROM pg_index i"
                " JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am am ON am.oid = c.relam"
                " JOIN pg_namespace n ON n.oid = c.relnamespace"
                " WHERE am.amname = 'btree' AND n.nspname = 'public'"
            )
        ).all()
        assert len(indexes) >= 10
        for table in storage.models.Base.metadata.tables:
            assert connection.execute(text(f"SELECT * FROM verify_heapam('{table}')")).all() == []


def test_every_acknowledged_iteration_survives_sigkill_and_the_database_stays_sound(
    database_url, engine, db, running_session
):
    session_id = running_session.id
    db.close()
    rng = random.Random(20240611)
    acknowledged: list[int] = []
    for _ in range(KILLS):
        acknowledged += kill_at_random(database_url, session_id, rng)

    check_integrity(engine)
    with storage.make_sessionmaker(engine)() as check:
        rows = storage.list_iterations(check, session_id)
        indices = [row.index for row in rows]
        session = storage.get_session(check, session_id)
        assert len(acknowledged) > KILLS  # each run got some way before its kill
        assert set(acknowledged) <= set(indices)
        assert len(acknowledged) == len(set(acknowledged))
        # No gap, no duplicate; the session row moved with exactly the rows that committed.
        assert indices == list(range(1, len(indices) + 1))
        assert session.next_iteration == len(indices) + 1
        assert session.personalizer_state == {"kind": "crash-test", "step": len(indices)}
        assert session.theta == 1.0 + (len(indices) + 1) / 1000
