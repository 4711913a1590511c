"""Alembic environment: migrate the engine that `storage.migrate` handed over."""

from typing import Any

from alembic import context
from alembic.autogenerate.api import AutogenContext
from sqlalchemy import Connection, text

from storage.models import Base
from storage.types import UTCDateTime


def render_item(type_: str, obj: Any, autogen_context: AutogenContext) -> str | bool:
    """Write `UTCDateTime` as the plain column type: a migration must not import app code,
    which will have changed by the time an old migration runs."""
    if type_ == "type" and isinstance(obj, UTCDateTime):
        return "sa.DateTime(timezone=True)"
    return False


def run_migrations(connection: Connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=Base.metadata,
        render_as_batch=True,  # SQLite cannot ALTER most things; batch mode copies the table
        compare_type=True,
        render_item=render_item,
    )
    with context.begin_transaction():
        context.run_migrations()


with context.config.attributes["engine"].connect() as connection:
    if connection.dialect.name != "sqlite":
        run_migrations(connection)
    else:
        # Batch mode rebuilds a table by copy, drop and rename; with foreign keys on, the drop
        # would fire ON DELETE actions on the rows that point at it. The pragma only works
        # outside a transaction; the commit ends the one `execute` opened, which alembic would
        # otherwise join and never commit.
        connection.execute(text("PRAGMA foreign_keys=OFF"))
        connection.commit()
        try:
            run_migrations(connection)
            violations = connection.execute(text("PRAGMA foreign_key_check")).all()
            if violations:
                raise RuntimeError(f"the migration broke foreign keys: {violations}")
        finally:
            # The connection goes back to the pool: leave it as every connection is.
            connection.rollback()
            connection.execute(text("PRAGMA foreign_keys=ON"))
            connection.commit()
