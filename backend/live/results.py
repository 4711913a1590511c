"""A session's result: the verdict over its scored reaches, with the counts it rests on.

Computed from the few columns of the scored reaches a verdict reads (`scored_rows`), never
from the stored states and trajectories; stored on the session when it ends, computed the
same way while it is open (reports).
"""

import dataclasses
from typing import Any

from sqlalchemy.orm import Session

import storage
from personalizer import verdict


def probe_amplitude(session: Any) -> float:
    """How far the personalizer's own probe moves θ from θ̂ (0 without a probe), from the
    stored settings alone (a result must not need the personalizer rebuilt)."""
    return session.personalizer_settings.get("dither_amplitude", 0.0)


def scored_rows(db: Session, session_id: int) -> list[list[Any]]:
    """[θ̂, its sd, the applied θ, the score] over the scored reaches in order: what a verdict
    reads (only those columns, not the stored states and trajectories)."""
    return storage.scored_columns(db, session_id)


def session_result(db: Session, session: Any) -> dict[str, Any]:
    """The session's result from its scored reaches, with the counts it rests on."""
    return result_of(session, scored_rows(db, session.id), session.next_iteration - 1)


def result_of(session: Any, rows: list[list[Any]], reaches: int) -> dict[str, Any]:
    """The result of `session` from `rows` (as `scored_rows` gives them) of its `reaches`
    (failed ones included), read on the session's range with its personalizer's probe."""
    theta_hats, sds, applied, scores = rows
    probe = probe_amplitude(session)
    found = verdict.assess(
        theta_hats,
        sds,
        applied,
        scores,
        probe_amplitude=probe,
        theta_min=session.theta_min,
        theta_max=session.theta_max,
    )
    tried = found.applied_range
    return {
        **dataclasses.asdict(found),
        "acceptable": tried is not None
        and tried[0] - probe - verdict.EDGE_TOLERANCE <= found.theta <= tried[1] + probe,
        "rule": verdict.RULE,
        "scored_reaches": len(theta_hats),
        "repeated_reaches": reaches - len(theta_hats),
    }
