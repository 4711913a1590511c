"""Leases: which server process drives each simulated session, and until when.

Revision ID: 0006_simulation_leases
Revises: 0005_state_once
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006_simulation_leases"
down_revision: str | None = "0005_state_once"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.add_column(sa.Column("driver", sa.String(length=64), nullable=True))
        batch.add_column(sa.Column("lease_expires_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.drop_column("lease_expires_at")
        batch.drop_column("driver")
