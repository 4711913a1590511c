"""Archiving: a patient or a session may leave the usual lists, every record kept.

Revision ID: 0008_archive
Revises: 0007_clinics
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008_archive"
down_revision: str | None = "0007_clinics"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("patients", "fitting_sessions")


def upgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("archived_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table) as batch:
            batch.drop_column("archived_at")
