"""Sign-in attempts counted in the database (every process counts the same ones), and the
browsers that signed a clinician in before.

Revision ID: 0014_sign_in_counts
Revises: 0013_pause_reason_code
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0014_sign_in_counts"
down_revision: str | None = "0013_pause_reason_code"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "sign_in_counts",
        sa.Column("key", sa.String(64), nullable=False),
        sa.Column("window_started_s", sa.Float(), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.PrimaryKeyConstraint("key", name=op.f("pk_sign_in_counts")),
    )
    op.create_index(
        op.f("ix_sign_in_counts_window_started_s"), "sign_in_counts", ["window_started_s"]
    )
    op.create_table(
        "known_devices",
        sa.Column("device", sa.String(64), nullable=False),
        sa.Column("clinician_id", sa.Integer(), nullable=False),
        sa.Column("signed_in_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["clinician_id"],
            ["clinicians.id"],
            name=op.f("fk_known_devices_clinician_id_clinicians"),
        ),
        sa.PrimaryKeyConstraint("device", name=op.f("pk_known_devices")),
    )
    op.create_index(op.f("ix_known_devices_clinician_id"), "known_devices", ["clinician_id"])
    op.create_index(op.f("ix_known_devices_signed_in_at"), "known_devices", ["signed_in_at"])


def downgrade() -> None:
    op.drop_index(op.f("ix_known_devices_signed_in_at"), "known_devices")
    op.drop_index(op.f("ix_known_devices_clinician_id"), "known_devices")
    op.drop_table("known_devices")
    op.drop_index(op.f("ix_sign_in_counts_window_started_s"), "sign_in_counts")
    op.drop_table("sign_in_counts")
