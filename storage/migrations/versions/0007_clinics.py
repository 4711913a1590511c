"""Clinics: every clinician and patient belongs to one; existing data joins a default clinic.

A patient's code is unique within their clinic (two clinics may each have a "P-001").

Revision ID: 0007_clinics
Revises: 0006_simulation_leases
"""

from collections.abc import Sequence
from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

revision: str = "0007_clinics"
down_revision: str | None = "0006_simulation_leases"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

DEFAULT_CLINIC = "Default clinic"


def upgrade() -> None:
    clinics = op.create_table(
        "clinics",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_clinics")),
    )
    connection = op.get_bind()
    has_data = connection.scalar(sa.text("SELECT count(*) FROM clinicians")) or connection.scalar(
        sa.text("SELECT count(*) FROM patients")
    )
    if has_data:
        op.bulk_insert(
            clinics, [{"id": 1, "name": DEFAULT_CLINIC, "created_at": datetime.now(UTC)}]
        )
        if connection.dialect.name == "postgresql":  # the explicit id left the sequence at 1
            op.execute("SELECT setval(pg_get_serial_sequence('clinics', 'id'), 1)")
    for table in ("clinicians", "patients"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("clinic_id", sa.Integer(), nullable=True))
        op.execute(f"UPDATE {table} SET clinic_id = 1")
        with op.batch_alter_table(table) as batch:
            batch.alter_column("clinic_id", existing_type=sa.Integer(), nullable=False)
            batch.create_foreign_key(
                batch.f(f"fk_{table}_clinic_id_clinics"), "clinics", ["clinic_id"], ["id"]
            )
            batch.create_index(batch.f(f"ix_{table}_clinic_id"), ["clinic_id"], unique=False)
    with op.batch_alter_table("patients") as batch:
        batch.drop_constraint(batch.f("uq_patients_code"), type_="unique")
        batch.create_unique_constraint(batch.f("uq_patients_clinic_id_code"), ["clinic_id", "code"])


def downgrade() -> None:
    with op.batch_alter_table("patients") as batch:
        batch.drop_constraint(batch.f("uq_patients_clinic_id_code"), type_="unique")
        batch.create_unique_constraint(batch.f("uq_patients_code"), ["code"])
    for table in ("patients", "clinicians"):
        with op.batch_alter_table(table) as batch:
            batch.drop_index(batch.f(f"ix_{table}_clinic_id"))
            batch.drop_constraint(batch.f(f"fk_{table}_clinic_id_clinics"), type_="foreignkey")
            batch.drop_column("clinic_id")
    op.drop_table("clinics")
