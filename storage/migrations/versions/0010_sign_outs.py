"""Sign-outs: a clinician's sign-in generation (raised to end all their tokens) and the tokens
signed out before they expire.

Revision ID: 0010_sign_outs
Revises: 0009_session_range
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0010_sign_outs"
down_revision: str | None = "0009_session_range"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("clinicians") as batch:
        batch.add_column(
            sa.Column("sign_in_generation", sa.Integer(), nullable=False, server_default="0")
        )
    op.create_table(
        "sign_outs",
        sa.Column("token_id", sa.String(64), nullable=False),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("token_id", name=op.f("pk_sign_outs")),
    )
    op.create_index(op.f("ix_sign_outs_expires_at"), "sign_outs", ["expires_at"])


def downgrade() -> None:
    op.drop_index(op.f("ix_sign_outs_expires_at"), "sign_outs")
    op.drop_table("sign_outs")
    with op.batch_alter_table("clinicians") as batch:
        batch.drop_column("sign_in_generation")
