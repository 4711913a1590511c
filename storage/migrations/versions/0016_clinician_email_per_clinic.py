"""A clinician's email is unique within their clinic, no longer across clinics: another
clinic may have its own account with the same email, and creating it tells nobody of the
first. Every account is kept as it is (the emails were unique across clinics, so they are
within each); the downgrade refuses while two clinics share an email.

Revision ID: 0016_clinician_email_per_clinic
Revises: 0015_packed_trajectories
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0016_clinician_email_per_clinic"
down_revision: str | None = "0015_packed_trajectories"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("clinicians") as batch:
        batch.drop_constraint(batch.f("uq_clinicians_email"), type_="unique")
        batch.create_unique_constraint(
            batch.f("uq_clinicians_clinic_id_email"), ["clinic_id", "email"]
        )


def downgrade() -> None:
    shared = op.get_bind().scalars(
        sa.text("SELECT email FROM clinicians GROUP BY email HAVING count(*) > 1")
    )
    if emails := shared.all():
        raise RuntimeError(
            f"{len(emails)} emails have accounts in several clinics: the schema before this"
            " revision keeps one account an email"
        )
    with op.batch_alter_table("clinicians") as batch:
        batch.drop_constraint(batch.f("uq_clinicians_clinic_id_email"), type_="unique")
        batch.create_unique_constraint(batch.f("uq_clinicians_email"), ["email"])
