"""Initial schema: clinicians, patients, fitting sessions, iterations, synergies, audit log.

Revision ID: 0001
Revises: -
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "clinicians",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("email", sa.String(length=254), nullable=False),
        sa.Column("display_name", sa.String(length=200), nullable=False),
        sa.Column("password_hash", sa.String(length=200), nullable=False),
        sa.Column(
            "role",
            sa.Enum(
                "clinician",
                "admin",
                name="role",
                native_enum=False,
                create_constraint=True,
                length=16,
            ),
            nullable=False,
        ),
        sa.Column("active", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_clinicians")),
        sa.UniqueConstraint("email", name=op.f("uq_clinicians_email")),
    )
    op.create_table(
        "audit_log",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("clinician_id", sa.Integer(), nullable=True),
        sa.Column("action", sa.String(length=32), nullable=False),
        sa.Column("patient_id", sa.Integer(), nullable=True),
        sa.Column("session_id", sa.Integer(), nullable=True),
        sa.Column("detail", sa.JSON(), nullable=True),
        sa.ForeignKeyConstraint(
            ["clinician_id"], ["clinicians.id"], name=op.f("fk_audit_log_clinician_id_clinicians")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_audit_log")),
    )
    with op.batch_alter_table("audit_log", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_audit_log_at"), ["at"], unique=False)
        batch_op.create_index(batch_op.f("ix_audit_log_patient_id"), ["patient_id"], unique=False)
        batch_op.create_index(batch_op.f("ix_audit_log_session_id"), ["session_id"], unique=False)

    op.create_table(
        "patients",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("code", sa.String(length=64), nullable=False),
        sa.Column("display_name", sa.String(length=200), nullable=True),
        sa.Column(
            "side",
            sa.Enum(
                "left", "right", name="side", native_enum=False, create_constraint=True, length=16
            ),
            nullable=True,
        ),
        sa.Column("upper_arm_cm", sa.Float(), nullable=True),
        sa.Column("forearm_cm", sa.Float(), nullable=True),
        sa.Column("notes", sa.Text(), nullable=True),
        sa.Column("created_by_id", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["created_by_id"], ["clinicians.id"], name=op.f("fk_patients_created_by_id_clinicians")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_patients")),
        sa.UniqueConstraint("code", name=op.f("uq_patients_code")),
    )
    op.create_table(
        "fitting_sessions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("patient_id", sa.Integer(), nullable=False),
        sa.Column("clinician_id", sa.Integer(), nullable=False),
        sa.Column(
            "task_kind",
            sa.Enum(
                "simulated",
                "kinematic",
                "connected",
                name="task_kind",
                native_enum=False,
                create_constraint=True,
                length=16,
            ),
            nullable=False,
        ),
        sa.Column("personalizer_kind", sa.String(length=32), nullable=False),
        sa.Column("personalizer_settings", sa.JSON(), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=True),
        sa.Column("subject", sa.JSON(), nullable=True),
        sa.Column("speed", sa.Float(), nullable=True),
        sa.Column("start_theta", sa.Float(), nullable=False),
        sa.Column("planned_iterations", sa.Integer(), nullable=False),
        sa.Column(
            "state",
            sa.Enum(
                "created",
                "running",
                "paused",
                "finished",
                "stopped",
                "failed",
                name="state",
                native_enum=False,
                create_constraint=True,
                length=16,
            ),
            nullable=False,
        ),
        sa.Column("failure", sa.Text(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("next_iteration", sa.Integer(), nullable=False),
        sa.Column("theta", sa.Float(), nullable=False),
        sa.Column("theta_hat", sa.Float(), nullable=False),
        sa.Column("personalizer_state", sa.JSON(), nullable=False),
        sa.Column("task_state", sa.JSON(), nullable=True),
        sa.Column("personalized_theta", sa.Float(), nullable=True),
        sa.Column("converged", sa.Boolean(), nullable=True),
        sa.Column("device_token_hash", sa.String(length=64), nullable=True),
        sa.CheckConstraint(
            "next_iteration >= 1", name=op.f("ck_fitting_sessions_next_iteration_positive")
        ),
        sa.CheckConstraint(
            "planned_iterations >= 1", name=op.f("ck_fitting_sessions_planned_iterations_positive")
        ),
        sa.ForeignKeyConstraint(
            ["clinician_id"],
            ["clinicians.id"],
            name=op.f("fk_fitting_sessions_clinician_id_clinicians"),
        ),
        sa.ForeignKeyConstraint(
            ["patient_id"], ["patients.id"], name=op.f("fk_fitting_sessions_patient_id_patients")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_fitting_sessions")),
    )
    with op.batch_alter_table("fitting_sessions", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_fitting_sessions_patient_id"), ["patient_id"], unique=False
        )

    op.create_table(
        "iterations",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("theta", sa.Float(), nullable=False),
        sa.Column("theta_hat", sa.Float(), nullable=False),
        sa.Column("score", sa.Float(), nullable=True),
        sa.Column("end_error_cm", sa.Float(), nullable=True),
        sa.Column("reach_time_s", sa.Float(), nullable=True),
        sa.Column("discarded", sa.Boolean(), nullable=False),
        sa.Column("filtered_score", sa.Float(), nullable=True),
        sa.Column("gradient", sa.Float(), nullable=True),
        sa.Column("curvature", sa.Float(), nullable=True),
        sa.Column("mode", sa.String(length=16), nullable=True),
        sa.Column("personalizer_state", sa.JSON(), nullable=False),
        sa.Column("task_state", sa.JSON(), nullable=True),
        sa.Column("trajectory", sa.JSON(), nullable=True),
        sa.Column("received_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint('"index" >= 1', name=op.f("ck_iterations_index_positive")),
        sa.CheckConstraint(
            "discarded OR score IS NOT NULL", name=op.f("ck_iterations_score_unless_discarded")
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["fitting_sessions.id"],
            name=op.f("fk_iterations_session_id_fitting_sessions"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_iterations")),
        sa.UniqueConstraint("session_id", "index", name=op.f("uq_iterations_session_id_index")),
    )
    op.create_table(
        "personalized_synergies",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("patient_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("theta", sa.Float(), nullable=False),
        sa.Column("converged", sa.Boolean(), nullable=False),
        sa.Column("evidence", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["patient_id"],
            ["patients.id"],
            name=op.f("fk_personalized_synergies_patient_id_patients"),
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["fitting_sessions.id"],
            name=op.f("fk_personalized_synergies_session_id_fitting_sessions"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_personalized_synergies")),
        sa.UniqueConstraint("session_id", name=op.f("uq_personalized_synergies_session_id")),
    )
    with op.batch_alter_table("personalized_synergies", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_personalized_synergies_patient_id"), ["patient_id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("personalized_synergies", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_personalized_synergies_patient_id"))

    op.drop_table("personalized_synergies")
    op.drop_table("iterations")
    with op.batch_alter_table("fitting_sessions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_fitting_sessions_patient_id"))

    op.drop_table("fitting_sessions")
    op.drop_table("patients")
    with op.batch_alter_table("audit_log", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_audit_log_session_id"))
        batch_op.drop_index(batch_op.f("ix_audit_log_patient_id"))
        batch_op.drop_index(batch_op.f("ix_audit_log_at"))

    op.drop_table("audit_log")
    op.drop_table("clinicians")
