"""The live path's statements on the DB-API connection itself.

A reach runs three statements: the session's read, its conditional UPDATE and the iteration's
INSERT. Through SQLAlchemy each costs more CPU (the compiled-cache lookup, parameter and result
processing) than SQLite's durable commit of all three, so these are written here once per
dialect as SQL text and run on the raw cursor of the Session's own connection, inside its
transaction; the values SQLAlchemy would convert (JSON, times, enums) are converted here, to
exactly what it stores and returns. A driver's error is raised as SQLAlchemy's own
(`sqlalchemy.exc.OperationalError`, `IntegrityError`, ...), as every other statement's is.
Everything else goes through the ORM or Core.
"""

import json
import re
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

import msgspec
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session

_ENCODER = msgspec.json.Encoder()
_NAME = re.compile(r":(\w+)")


def sql(text: str, dialect: str) -> str:
    """`text` with ``:name`` parameters, for `dialect`'s driver (``%(name)s`` for psycopg)."""
    if dialect == "postgresql":
        return _NAME.sub(r"%(\1)s", text.replace("%", "%%"))
    return text


@contextmanager
def cursor(db: Session) -> Iterator[Any]:
    """A cursor of `db`'s connection, in its transaction; driver errors as SQLAlchemy's."""
    connection = db.connection()
    raw = connection.connection.dbapi_connection.cursor()
    try:
        yield raw
    except connection.dialect.loaded_dbapi.Error as error:
        raise DBAPIError.instance(
            None, None, error, connection.dialect.loaded_dbapi.Error
        ) from error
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
    """A stored JSON value read back (SQLite's text, decoded; psycopg decodes its own)."""
    return json.loads(value) if isinstance(value, str) else value
