"""Session results a clinician accepts or rejects; hold, notes, one live session per patient.

Revision ID: 0003
Revises: 0002

Existing data: a finished session's personalized θ and convergence flag become its `result`
(without an interval: those sessions reported none). Its synergy stays the patient's only if
it had converged (accepted by the earlier version, so `accepted_by_id` is null); an
unconverged one is removed from the patient and left undecided on its session, for a
clinician to accept or reject.
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

_END_REASONS = ("planned", "confident", "stopped", "too-many-failed-reaches")
_LIVE = sa.text("state IN ('running', 'paused')")


def upgrade() -> None:
    op.create_table(
        "session_notes",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("clinician_id", sa.Integer(), nullable=False),
        sa.Column("text", sa.Text(), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["clinician_id"],
            ["clinicians.id"],
            name=op.f("fk_session_notes_clinician_id_clinicians"),
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["fitting_sessions.id"],
            name=op.f("fk_session_notes_session_id_fitting_sessions"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_session_notes")),
    )
    op.create_index(op.f("ix_session_notes_session_id"), "session_notes", ["session_id"])
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.add_column(
            sa.Column(
                "stop_when_confident", sa.Boolean(), nullable=False, server_default=sa.false()
            )
        )
        batch.add_column(sa.Column("prior_session_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("held_theta", sa.Float(), nullable=True))
        batch.add_column(sa.Column("pause_reason", sa.Text(), nullable=True))
        batch.add_column(sa.Column("result", sa.JSON(), nullable=True))
        batch.add_column(
            sa.Column(
                "end_reason",
                sa.Enum(
                    *_END_REASONS,
                    name="end_reason",
                    native_enum=False,
                    create_constraint=True,
                    length=32,
                ),
                nullable=True,
            )
        )
        batch.add_column(sa.Column("accepted", sa.Boolean(), nullable=True))
        batch.add_column(sa.Column("decided_by_id", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("decided_at", sa.DateTime(timezone=True), nullable=True))
        batch.create_foreign_key(
            op.f("fk_fitting_sessions_prior_session_id_fitting_sessions"),
            "fitting_sessions",
            ["prior_session_id"],
            ["id"],
        )
        batch.create_foreign_key(
            op.f("fk_fitting_sessions_decided_by_id_clinicians"),
            "clinicians",
            ["decided_by_id"],
            ["id"],
        )
    with op.batch_alter_table("iterations") as batch:
        batch.add_column(sa.Column("held", sa.Boolean(), nullable=False, server_default=sa.false()))
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.add_column(sa.Column("accepted_by_id", sa.Integer(), nullable=True))
        batch.create_foreign_key(
            op.f("fk_personalized_synergies_accepted_by_id_clinicians"),
            "clinicians",
            ["accepted_by_id"],
            ["id"],
        )
    _move_results()
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.drop_column("converged")
        batch.drop_column("evidence")
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.drop_column("personalized_theta")
        batch.drop_column("converged")
    op.create_index(
        "uq_fitting_sessions_one_live_per_patient",
        "fitting_sessions",
        ["patient_id"],
        unique=True,
        sqlite_where=_LIVE,
        postgresql_where=_LIVE,
    )


def _move_results() -> None:
    connection = op.get_bind()
    sessions = sa.table(
        "fitting_sessions",
        sa.column("id", sa.Integer()),
        sa.column("state", sa.String()),
        sa.column("personalized_theta", sa.Float()),
        sa.column("converged", sa.Boolean()),
        sa.column("result", sa.JSON()),
        sa.column("end_reason", sa.String()),
        sa.column("accepted", sa.Boolean()),
    )
    synergies = sa.table(
        "personalized_synergies",
        sa.column("session_id", sa.Integer()),
        sa.column("converged", sa.Boolean()),
        sa.column("evidence", sa.JSON()),
    )
    evidence = {
        session_id: value
        for session_id, value in connection.execute(
            sa.select(synergies.c.session_id, synergies.c.evidence)
        )
    }
    iterations = sa.table(
        "iterations",
        sa.column("session_id", sa.Integer()),
        sa.column("theta", sa.Float()),
        sa.column("discarded", sa.Boolean()),
    )
    applied = {
        session_id: (low, high)
        for session_id, low, high in connection.execute(
            sa.select(
                iterations.c.session_id,
                sa.func.min(iterations.c.theta),
                sa.func.max(iterations.c.theta),
            )
            .where(iterations.c.discarded.is_(False))
            .group_by(iterations.c.session_id)
        )
    }
    rows = connection.execute(
        sa.select(sessions.c.id, sessions.c.personalized_theta, sessions.c.converged).where(
            sessions.c.state == "finished"
        )
    ).all()
    for session_id, theta, converged in rows:
        tried = applied.get(session_id)
        result = {
            "theta": theta,
            "sd": None,
            "lower": None,
            "upper": None,
            "verdict": "converged" if converged else "not-converged",
            "reason": "recorded by an earlier version, which reported no interval",
            "applied_range": list(tried) if tried else None,
            "acceptable": tried is not None,
            "evidence": evidence.get(session_id) or {},
        }
        connection.execute(
            sa.update(sessions)
            .where(sessions.c.id == session_id)
            .values(result=result, end_reason="planned", accepted=True if converged else None)
        )
    connection.execute(sa.delete(synergies).where(synergies.c.converged.is_(False)))
    connection.execute(
        sa.update(sessions).where(sessions.c.state == "stopped").values(end_reason="stopped")
    )


def downgrade() -> None:
    op.drop_index("uq_fitting_sessions_one_live_per_patient", table_name="fitting_sessions")
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.add_column(sa.Column("personalized_theta", sa.Float(), nullable=True))
        batch.add_column(sa.Column("converged", sa.Boolean(), nullable=True))
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.add_column(
            sa.Column("converged", sa.Boolean(), nullable=False, server_default=sa.true())
        )
        batch.add_column(sa.Column("evidence", sa.JSON(), nullable=False, server_default="{}"))
    connection = op.get_bind()
    connection.execute(
        sa.text(
            "UPDATE fitting_sessions SET personalized_theta = "
            "(SELECT theta FROM personalized_synergies s "
            "WHERE s.session_id = fitting_sessions.id), "
            "converged = (accepted IS NOT NULL AND accepted)"
        )
    )
    with op.batch_alter_table("personalized_synergies") as batch:
        batch.drop_constraint(
            op.f("fk_personalized_synergies_accepted_by_id_clinicians"), type_="foreignkey"
        )
        batch.drop_column("accepted_by_id")
    with op.batch_alter_table("iterations") as batch:
        batch.drop_column("held")
    with op.batch_alter_table("fitting_sessions") as batch:
        batch.drop_constraint(
            op.f("fk_fitting_sessions_decided_by_id_clinicians"), type_="foreignkey"
        )
        batch.drop_constraint(
            op.f("fk_fitting_sessions_prior_session_id_fitting_sessions"), type_="foreignkey"
        )
        batch.drop_constraint(op.f("ck_fitting_sessions_end_reason"), type_="check")
        for column in (
            "decided_at",
            "decided_by_id",
            "accepted",
            "end_reason",
            "result",
            "pause_reason",
            "held_theta",
            "prior_session_id",
            "stop_when_confident",
        ):
            batch.drop_column(column)
    op.drop_index(op.f("ix_session_notes_session_id"), table_name="session_notes")
    op.drop_table("session_notes")
