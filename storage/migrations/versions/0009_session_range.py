"""The safe range and step, per session; sessions imported from a file.

A session gains `theta_min`, `theta_max` and `max_step`, stored once: upgrading moves the
range a session's personalizer settings held into the columns (0.8, 2.4 and 0.1 where they
held none: the range every session ran in until now) and strips it from the settings. The
task kind `imported` is allowed: a finished session read from a file another system recorded.

Downgrading puts the range back into the settings (`max_step` only for the tunings whose
settings had one when this migration was written) and keeps imported sessions as
`connected` ones, every row kept.

Revision ID: 0009_session_range
Revises: 0008_archive
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009_session_range"
down_revision: str | None = "0008_archive"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

DEFAULTS = {"theta_min": 0.8, "theta_max": 2.4, "max_step": 0.1}
"""The range and step of every session before sessions had their own."""
WITH_MAX_STEP = ("bayes-quadratic", "bo", "bo-limited")
"""The tunings whose settings held a ``max_step`` when this migration was written."""
TASK_KINDS = ("simulated", "kinematic", "connected")

sessions = sa.table(
    "fitting_sessions",
    sa.column("id", sa.Integer),
    sa.column("task_kind", sa.String),
    sa.column("personalizer_kind", sa.String),
    sa.column("personalizer_settings", sa.JSON),
    *(sa.column(name, sa.Float) for name in DEFAULTS),
)


def _task_kinds(batch, kinds: Sequence[str]) -> None:
    batch.drop_constraint(batch.f("ck_fitting_sessions_task_kind"), type_="check")
    listed = ", ".join(f"'{kind}'" for kind in kinds)
    batch.create_check_constraint("task_kind", sa.text(f"task_kind IN ({listed})"))


def upgrade() -> None:
    with op.batch_alter_table("fitting_sessions") as batch:
        for name, default in DEFAULTS.items():
            batch.add_column(
                sa.Column(name, sa.Float(), nullable=False, server_default=str(default))
            )
        _task_kinds(batch, (*TASK_KINDS, "imported"))
    with op.batch_alter_table("fitting_sessions") as batch:
        for name in DEFAULTS:
            batch.alter_column(name, server_default=None)
    connection = op.get_bind()
    rows = connection.execute(sa.select(sessions.c.id, sessions.c.personalizer_settings)).all()
    for row in rows:
        settings = dict(row.personalizer_settings)
        values = {name: settings.pop(name, None) for name in DEFAULTS}
        values = {k: DEFAULTS[k] if v is None else v for k, v in values.items()}
        connection.execute(
            sessions.update()
            .where(sessions.c.id == row.id)
            .values(personalizer_settings=settings, **values)
        )


def downgrade() -> None:
    connection = op.get_bind()
    columns = (sessions.c.id, sessions.c.personalizer_kind, sessions.c.personalizer_settings)
    rows = connection.execute(sa.select(*columns, *(sessions.c[n] for n in DEFAULTS))).all()
    for row in rows:
        settings = {**row.personalizer_settings, "theta_min": row.theta_min}
        settings["theta_max"] = row.theta_max
        if row.personalizer_kind in WITH_MAX_STEP:
            settings["max_step"] = row.max_step
        connection.execute(
            sessions.update().where(sessions.c.id == row.id).values(personalizer_settings=settings)
        )
    connection.execute(
        sessions.update().where(sessions.c.task_kind == "imported").values(task_kind="connected")
    )
    with op.batch_alter_table("fitting_sessions") as batch:
        _task_kinds(batch, TASK_KINDS)
        for name in DEFAULTS:
            batch.drop_column(name)
