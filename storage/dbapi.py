"""The live path's statements on the DB-API connection itself.

A reach runs the session's read, its conditional UPDATE and the iteration's INSERT (on
PostgreSQL the two writes are one statement, `storage.iterations`). Through SQLAlchemy each
costs more CPU (the compiled-cache lookup, parameter and result processing) than SQLite's
durable commit of all three, so these are written here once per dialect as SQL text and run
on the raw cursor of the caller's connection, inside its transaction; the values SQLAlchemy
would convert (JSON, times, enums) are converted here, to exactly what it stores and returns.
A driver's error is raised as SQLAlchemy's own (`sqlalchemy.exc.OperationalError`,
`IntegrityError`, ...), as every other statement's is.
Everything else goes through the ORM or Core.

That connection is a Session's, or for a reach one of the engine's pooled connections checked
out alone (`connect`, a `Raw`): a Session's set-up, commit and close cost more CPU than the
three statements do, a pooled connection's a fifth of that. The functions here take either.
"""

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

import msgspec
from sqlalchemy import Engine
from sqlalchemy.engine import Dialect
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session

_ENCODER = msgspec.json.Encoder()
_DECODER = msgspec.json.Decoder()
_NAME = re.compile(r":(\w+)")


def sql(text: str, dialect: str) -> str:
    """`text` with ``:name`` parameters, for `dialect`'s driver (``%(name)s`` for psycopg)."""
    if dialect == "postgresql":
        return _NAME.sub(r"%(\1)s", text.replace("%", "%%"))
    return text


class Raw:
    """One of an engine's pooled DB-API connections, checked out (`connect`)."""

    __slots__ = ("connection", "dialect")

    def __init__(self, connection: Any, dialect: Dialect) -> None:
        self.connection = connection
        self.dialect = dialect

    def commit(self) -> None:
        with translated(self.dialect):
            self.connection.commit()

    def rollback(self) -> None:
        with translated(self.dialect):
            self.connection.rollback()

    def close(self) -> None:
        """Back to the pool (what was not committed is rolled back), as the pool's others are:
        out of autocommit."""
        if self.dialect.name == "postgresql":
            try:
                self.connection.rollback()  # nothing, unless a `begin` was left open
                self.connection.driver_connection.autocommit = False
            except self.dialect.loaded_dbapi.Error:
                self.connection.invalidate()  # broken: it is not put back in the pool
        self.connection.close()


def checked_out(engine: Engine) -> Raw:
    """A pooled connection of `engine`, out of the pool until its `close`.

    On PostgreSQL it is in autocommit while checked out: each statement is its own
    transaction, so a reach's read and its write (one statement, `storage.iterations`) are one
    round trip each, where BEGIN and COMMIT would be two more; what needs several statements
    together opens a transaction with `begin`."""
    with translated(engine.dialect):
        connection = engine.raw_connection()
    raw = Raw(connection, engine.dialect)
    if engine.dialect.name == "postgresql":
        try:
            with translated(engine.dialect):
                connection.driver_connection.autocommit = True
        except BaseException:
            connection.close()
            raise
    return raw


@contextmanager
def connect(engine: Engine) -> Iterator[Raw]:
    """A pooled connection of `engine` for a few raw statements; back to the pool after (what
    was not committed is rolled back)."""
    raw = checked_out(engine)
    try:
        yield raw
    finally:
        raw.close()


def begin(db: Session | Raw, cursor: Any) -> None:
    """The statements that follow on `cursor` commit together: a transaction, where `db` is a
    connection in autocommit (`connect` on PostgreSQL); a Session's always is one."""
    if isinstance(db, Raw) and db.dialect.name == "postgresql":
        cursor.execute("BEGIN")


@contextmanager
def translated(dialect: Dialect) -> Iterator[None]:
    """The driver's errors raised as SQLAlchemy's (`OperationalError`, `IntegrityError`, ...)."""
    try:
        yield
    except dialect.loaded_dbapi.Error as error:
        raise DBAPIError.instance(None, None, error, dialect.loaded_dbapi.Error) from error


def dialect_name(db: Session | Raw) -> str:
    return db.dialect.name if isinstance(db, Raw) else db.get_bind().dialect.name


@contextmanager
def cursor(db: Session | Raw) -> Iterator[Any]:
    """A cursor of `db`'s connection, in its transaction; driver errors as SQLAlchemy's."""
    if isinstance(db, Raw):
        connection, dialect = db.connection, db.dialect
    else:
        bound = db.connection()
        connection, dialect = bound.connection.dbapi_connection, bound.dialect
    raw = connection.cursor()
    try:
        with translated(dialect):
            yield raw
    finally:
        raw.close()


def json_text(value: Any) -> str | None:
    """JSON text of a value (None stays NULL); NaN refused, as the engine's serialiser does."""
    if value is None:
        return None
    text = _ENCODER.encode(value)
    if b"null" in text:  # msgspec writes NaN as null: let json refuse it
        return json.dumps(value, allow_nan=False)
    return text.decode()


def time_param(value: datetime, dialect: str) -> datetime | str:
    """An aware time as SQLAlchemy stores it: SQLite's text in UTC, else the value."""
    value = value.astimezone(UTC)
    if dialect == "sqlite":
        return value.replace(tzinfo=None).isoformat(sep=" ", timespec="microseconds")
    return value


def time_value(value: datetime | str | None) -> datetime | None:
    """A stored time read back aware, in UTC (`types.UTCDateTime`)."""
    if value is None:
        return None
    if isinstance(value, str):
        return datetime.fromisoformat(value).replace(tzinfo=UTC)
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def json_value(value: Any) -> Any:
    """A stored JSON value read back (SQLite's text, decoded; psycopg decodes its own).
    msgspec decodes a session's settings at a fifth of `json`'s cost, to the same values; what
    it will not take (a number beyond a float, a lone surrogate) `json` decodes."""
    if not isinstance(value, str):
        return value
    try:
        return _DECODER.decode(value)
    except msgspec.DecodeError:
        return json.loads(value)
