"""Messages between server processes over PostgreSQL's LISTEN/NOTIFY (nothing on SQLite).

`announce` queues a message inside the caller's transaction: PostgreSQL delivers it when,
and only if, that transaction commits, to every listening connection, in commit order. So a
message about a stored reach is never seen before the reach is stored, is not lost once it
is, and the messages of one session arrive in the order its reaches were stored, whichever
process stored them. A `Listener` receives them on its own connection, in its own thread.
"""

import logging
import threading
from collections.abc import Callable

from sqlalchemy import Connection, Engine, text
from sqlalchemy.orm import Session

from storage import dbapi

log = logging.getLogger(__name__)

CHANNEL = "synergyfit_events"
MAX_PAYLOAD_BYTES = 7999
"""PostgreSQL refuses a payload of 8000 bytes or more (and with it the whole transaction)."""

NOTIFY_CALL = f"pg_notify('{CHANNEL}', :payload)"
"""`announce` as SQL, for a ``payload`` parameter (PostgreSQL): a reach's own statement
selects it (`storage.iterations`)."""
_NOTIFY = text(f"SELECT {NOTIFY_CALL}")
RAW_NOTIFY = dbapi.sql(f"SELECT {NOTIFY_CALL}", "postgresql")
"""`announce` as psycopg's statement, for a DB-API cursor (a reach's end, `storage.iterations`)."""


def crosses_processes(engine: Engine) -> bool:
    """Whether messages reach other processes: only PostgreSQL has LISTEN/NOTIFY."""
    return engine.dialect.name == "postgresql"


def announce(db: Session | Connection | dbapi.Raw, payload: str) -> None:
    """Deliver `payload` to every listener when the current transaction commits (at once on
    a pooled connection of its own, `dbapi.connect`: it is in autocommit)."""
    if isinstance(db, dbapi.Raw):
        if db.dialect.name == "postgresql":
            with dbapi.cursor(db) as cursor:
                cursor.execute(RAW_NOTIFY, {"payload": payload})
        return
    connection = db.connection() if isinstance(db, Session) else db
    if connection.dialect.name != "postgresql":
        return
    connection.execute(_NOTIFY, {"payload": payload})


class Listener:
    """Calls `deliver(payload)` for every announced message, in commit order, in a thread.

    After a lost connection it reconnects, and calls `resync()` first: messages announced
    while it was away are gone, so whoever relies on them must catch up from the tables.
    """

    def __init__(
        self, engine: Engine, deliver: Callable[[str], None], resync: Callable[[], None]
    ) -> None:
        self._conninfo = engine.url.set(drivername="postgresql").render_as_string(
            hide_password=False
        )
        self._deliver = deliver
        self._resync = resync
        self._stopping = threading.Event()
        self._listening = threading.Event()
        self._thread = threading.Thread(target=self._run, name="notify-listener", daemon=True)

    def start(self, timeout_s: float = 10.0) -> None:
        """Start, and return once listening: nothing committed after this is missed."""
        self._thread.start()
        if not self._listening.wait(timeout_s):
            raise RuntimeError("could not LISTEN on the database")

    def stop(self) -> None:
        self._stopping.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        import psycopg  # PostgreSQL's driver: only installed where PostgreSQL is used

        first = True
        while not self._stopping.is_set():
            try:
                with psycopg.connect(self._conninfo, autocommit=True) as connection:
                    connection.execute(f"LISTEN {CHANNEL}")
                    if not first:
                        self._resync()
                    first = False
                    self._listening.set()
                    while not self._stopping.is_set():
                        for message in connection.notifies(timeout=0.5):
                            self._deliver(message.payload)
            except psycopg.OperationalError as error:
                log.warning("lost the LISTEN connection (%s): reconnecting", error)
                self._stopping.wait(0.5)
