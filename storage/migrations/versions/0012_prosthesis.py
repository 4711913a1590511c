"""The record of a real patient and the θ on their prosthesis.

Patients gain the amputation level, the measured residual-limb length (apart from the
kinematic model's segment lengths) and the prosthesis's model and serial; the
`prosthesis_configurations` table keeps which accepted θ was sent to which prosthesis, and
since when the device holds it. A session note keeps the reach it was written at.

Revision ID: 0012_prosthesis
Revises: 0011_signatures
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0012_prosthesis"
down_revision: str | None = "0011_signatures"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

LEVELS = ("transhumeral", "elbow-disarticulation", "shoulder-disarticulation")
PATIENT_COLUMNS = ("amputation_level", "residual_limb_cm", "prosthesis_model", "prosthesis_serial")


def upgrade() -> None:
    with op.batch_alter_table("patients") as batch:
        batch.add_column(
            sa.Column(
                "amputation_level",
                sa.Enum(
                    *LEVELS,
                    name="amputation_level",
                    native_enum=False,
                    create_constraint=True,
                    length=32,
                ),
                nullable=True,
            )
        )
        batch.add_column(sa.Column("residual_limb_cm", sa.Float(), nullable=True))
        batch.add_column(sa.Column("prosthesis_model", sa.String(length=100), nullable=True))
        batch.add_column(sa.Column("prosthesis_serial", sa.String(length=64), nullable=True))
    with op.batch_alter_table("session_notes") as batch:
        batch.add_column(sa.Column("reach", sa.Integer(), nullable=True))
    op.create_table(
        "prosthesis_configurations",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("patient_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("signature_id", sa.Integer(), nullable=False),
        sa.Column("serial", sa.String(length=64), nullable=False),
        sa.Column("theta", sa.Float(), nullable=False),
        sa.Column("requested_by_id", sa.Integer(), nullable=False),
        sa.Column("requested_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("acknowledged_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["patient_id"],
            ["patients.id"],
            name=op.f("fk_prosthesis_configurations_patient_id_patients"),
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["fitting_sessions.id"],
            name=op.f("fk_prosthesis_configurations_session_id_fitting_sessions"),
        ),
        sa.ForeignKeyConstraint(
            ["signature_id"],
            ["signatures.id"],
            name=op.f("fk_prosthesis_configurations_signature_id_signatures"),
        ),
        sa.ForeignKeyConstraint(
            ["requested_by_id"],
            ["clinicians.id"],
            name=op.f("fk_prosthesis_configurations_requested_by_id_clinicians"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_prosthesis_configurations")),
    )
    with op.batch_alter_table("prosthesis_configurations") as batch:
        batch.create_index(
            batch.f("ix_prosthesis_configurations_patient_id"), ["patient_id"], unique=False
        )


def downgrade() -> None:
    op.drop_table("prosthesis_configurations")
    with op.batch_alter_table("session_notes") as batch:
        batch.drop_column("reach")
    with op.batch_alter_table("patients") as batch:
        batch.drop_constraint(batch.f("ck_patients_amputation_level"), type_="check")
        for name in PATIENT_COLUMNS:
            batch.drop_column(name)
