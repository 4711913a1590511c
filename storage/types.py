"""Column types that behave the same on SQLite and PostgreSQL."""

from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, DateTime, LargeBinary
from sqlalchemy.engine import Dialect
from sqlalchemy.types import TypeDecorator


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """An aware UTC datetime in, an aware UTC datetime out, on every backend.

    PostgreSQL keeps the offset (`timestamptz`) but SQLite stores text without one and
    returns naive values; normalising here means no caller ever compares naive with aware.
    """

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}: pass an aware UTC time")
        return value.astimezone(UTC)

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


class EncodedJSON(TypeDecorator[str]):
    """A JSON value already encoded by the caller, written as its text (encoded once).

    For writing into a `JSON` column: SQLite stores JSON as that text; PostgreSQL gets it
    as a `json` parameter. Read such a column back as text with ``cast(column, Text)``.
    """

    impl = JSON
    cache_ok = True

    def bind_processor(self, dialect: Dialect) -> Callable[[str | None], Any] | None:
        if dialect.name != "postgresql":
            return None
        from psycopg.types.json import Json

        def as_is(text: str) -> str:
            return text

        return lambda text: None if text is None else Json(text, dumps=as_is)


class PackedTrajectory(TypeDecorator[dict[str, Any]]):
    """A reach's trajectory in, the same out, stored in its compact binary form
    (`storage.trajectories`): bytes on SQLite (BLOB) and PostgreSQL (bytea)."""

    impl = LargeBinary
    cache_ok = True

    # The codec (numpy) is imported when a trajectory is first stored or read, not with the
    # models: the HTTP layer's error mapping imports storage and stays free of numerics.

    def process_bind_param(self, value: dict[str, Any] | None, dialect: Dialect) -> bytes | None:
        from storage import trajectories

        return trajectories.pack(value)

    def process_result_value(self, value: bytes | None, dialect: Dialect) -> dict[str, Any] | None:
        from storage import trajectories

        return trajectories.unpack(value)
