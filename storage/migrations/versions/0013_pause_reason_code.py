"""A session's `pause_reason` is a code (`PauseReason`), worded by its readers.

The service pauses a session for one reason, failed reaches in a row, which this column
held as a sentence; every sentence it held becomes that reason's code.

Revision ID: 0013_pause_reason_code
Revises: 0012_prosthesis
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0013_pause_reason_code"
down_revision: str | None = "0012_prosthesis"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

FAILED_REACHES = "failed-reaches"
SENTENCE = "10 failed reaches in a row: check the task and the patient, then resume or stop"


def upgrade() -> None:
    op.execute(
        sa.text(
            "UPDATE fitting_sessions SET pause_reason = :code WHERE pause_reason IS NOT NULL"
        ).bindparams(code=FAILED_REACHES)
    )


def downgrade() -> None:
    op.execute(
        sa.text(
            "UPDATE fitting_sessions SET pause_reason = :sentence WHERE pause_reason = :code"
        ).bindparams(sentence=SENTENCE, code=FAILED_REACHES)
    )
