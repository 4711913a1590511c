"""State stored once: the personalizer's kind and settings leave its state, iterations keep
what changed at their reach.

The session row's `personalizer_state` held the kind and settings again, beside the
`personalizer_kind` and `personalizer_settings` columns, and every iteration row held a full
copy of the personalizer and task state. Upgrading moves the settings the state held (the
ones the personalizer really ran with) into `personalizer_settings`, strips kind and settings
from the state, and drops the per-row copies: the session row holds the state after the
latest reach, which is all a resumed session reads.

Downgrading puts kind and settings back into the state; the per-row copies are not recovered
(each row gets an empty object), since only the latest state was ever read.

Revision ID: 0005_state_once
Revises: 0004
"""

import json
from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005_state_once"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

ALGORITHM_OF_TUNING = {
    "grey-box": "grey-box",
    "paper": "grey-box",
    "black-box": "black-box",
    "bo": "bayesopt",
    "bo-limited": "bayesopt",
    "bayes-quadratic": "bayes-quadratic",
}
"""The personalizer kind each tuning name ran as when this migration was written."""

sessions = sa.table(
    "fitting_sessions",
    sa.column("id", sa.Integer),
    sa.column("personalizer_kind", sa.String),
    sa.column("personalizer_settings", sa.JSON),
    sa.column("personalizer_state", sa.JSON),
)


def _rewrite(change) -> None:
    connection = op.get_bind()
    rows = connection.execute(
        sa.select(
            sessions.c.id,
            sessions.c.personalizer_kind,
            sessions.c.personalizer_settings,
            sessions.c.personalizer_state,
        )
    ).all()
    for row in rows:
        settings, state = change(row)
        connection.execute(
            sessions.update()
            .where(sessions.c.id == row.id)
            .values(personalizer_settings=settings, personalizer_state=state)
        )


def _strip(row) -> tuple[dict, dict]:
    state = dict(row.personalizer_state)
    state.pop("kind", None)
    return state.pop("settings", row.personalizer_settings), state


def _restore(row) -> tuple[dict, dict]:
    kind = ALGORITHM_OF_TUNING.get(row.personalizer_kind, row.personalizer_kind)
    settings = row.personalizer_settings
    return settings, {"kind": kind, "settings": settings, **row.personalizer_state}


def upgrade() -> None:
    _rewrite(_strip)
    with op.batch_alter_table("iterations") as batch:
        batch.drop_column("personalizer_state")
        batch.drop_column("task_state")


def downgrade() -> None:
    with op.batch_alter_table("iterations") as batch:
        batch.add_column(
            sa.Column(
                "personalizer_state", sa.JSON(), nullable=False, server_default=json.dumps({})
            )
        )
        batch.add_column(sa.Column("task_state", sa.JSON(), nullable=True))
    with op.batch_alter_table("iterations") as batch:
        batch.alter_column("personalizer_state", server_default=None)
    _rewrite(_restore)
