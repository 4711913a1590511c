"""Iterations keep their trajectory packed (`storage.trajectories`), not as JSON text.

A reach's trajectory was its JSON (about 120 kB for 2,000 samples); it becomes the packed
binary form (micro-units, differences, compressed: a tenth or less). Every stored trajectory
is converted, a batch of rows at a time; the downgrade converts them back to JSON.

Revision ID: 0015_packed_trajectories
Revises: 0014_sign_in_counts
"""

from collections.abc import Callable, Sequence
from typing import Any

import sqlalchemy as sa
from alembic import op

from storage import trajectories

revision: str = "0015_packed_trajectories"
down_revision: str | None = "0014_sign_in_counts"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BATCH = 200
"""Rows converted a statement (each up to a few hundred kilobytes)."""


def upgrade() -> None:
    _convert(sa.JSON(), sa.LargeBinary(), trajectories.pack)


def downgrade() -> None:
    _convert(sa.LargeBinary(), sa.JSON(), trajectories.unpack)


def _convert(old: sa.types.TypeEngine, new: sa.types.TypeEngine, change: Callable) -> None:
    """`trajectory` of type `old` becomes a column of type `new`, each value `change`d."""
    with op.batch_alter_table("iterations") as batch:
        batch.add_column(sa.Column("trajectory_new", new, nullable=True))
    rows = sa.table(
        "iterations",
        sa.column("id", sa.Integer),
        sa.column("trajectory", old),
        sa.column("trajectory_new", new),
    )
    db = op.get_bind()
    after = 0
    while True:
        batch_rows: Sequence[Any] = db.execute(
            sa.select(rows.c.id, rows.c.trajectory)
            .where(rows.c.id > after, rows.c.trajectory.is_not(None))
            .order_by(rows.c.id)
            .limit(BATCH)
        ).all()
        if not batch_rows:
            break
        db.execute(
            rows.update()
            .where(rows.c.id == sa.bindparam("row_id"))
            .values(trajectory_new=sa.bindparam("value")),
            [{"row_id": row.id, "value": change(row.trajectory)} for row in batch_rows],
        )
        after = batch_rows[-1].id
    with op.batch_alter_table("iterations") as batch:
        batch.drop_column("trajectory")
        batch.alter_column("trajectory_new", new_column_name="trajectory")
