"""Signed decisions: who accepted, rejected or revoked a result, when, what it meant, why.

Adds the `signatures` table and `personalized_synergies.revoked_at` (a revoked θ stays in
the patient's history and is nobody's θ). Decisions made before are kept as they are, on
their sessions, unsigned.

Revision ID: 0011_signatures
Revises: 0010_sign_outs
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0011_signatures"
down_revision: str | None = "0010_sign_outs"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "signatures",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("clinician_id", sa.Integer(), nullable=False),
        sa.Column(
            "action",
            sa.Enum(
                "accept",
                "reject",
                "revoke",
                name="signed_action",
                native_enum=False,
                create_constraint=True,
                length=16,
            ),
            nullable=False,
        ),
        sa.Column("meaning", sa.Text(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("override", sa.Boolean(), nullable=False),
        sa.Column("theta", sa.Float(), nullable=True),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["clinician_id"], ["clinicians.id"], name=op.f("fk_signatures_clinician_id_clinicians")
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["fitting_sessions.id"],
            name=op.f("fk_signatures_session_id_fitting_sessions"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_signatures")),
    )
    with op.batch_alter_table("signatures") as batch:
        batch.create_index(batch.f("ix_signatures_session_id"), ["session_id"], unique=False)
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.add_column(sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.drop_column("revoked_at")
    op.drop_table("signatures")
