"""A session recorded by another system, imported from its file: a finished, read-only session.

The file's reaches (`personalizer.recorded`) are replayed through the product's personalizer
on the range they cover, and stored as the iterations of a session of task `imported`, each
with what the personalizer made of it; the session is finished at once with its result, read
from them exactly as a live session's is (`results.result_of`). From then on it is a session
like any other, shown, compared, reported, exported and decided on; it was never running, so
a start, a hold or a reach is refused (409 `wrong-state`: it is finished).
"""

from typing import Any

from sqlalchemy.orm import Session

import storage
from backend.contracts import AuditAction
from backend.live import results
from backend.live.lifecycle import stored_settings
from personalizer import recorded
from storage import FittingSession, Patient, TaskKind


def iteration_rows(replayed: recorded.Replayed) -> list[dict[str, Any]]:
    """The iteration rows of the replayed reaches, in order (a failed reach keeps the
    estimate of the reach before it, as on the live path)."""
    rows, theta_hat = [], replayed.reaches[0].theta
    for reach, step in zip(replayed.reaches, replayed.steps, strict=True):
        row: dict[str, Any] = {"theta": reach.theta, "score": reach.score, "held": False}
        if step is None:
            rows.append(row | {"theta_hat": theta_hat, "discarded": True})
            continue
        theta_hat = step.theta_hat
        rows.append(
            row
            | {
                "theta_hat": step.theta_hat,
                "discarded": False,
                "filtered_score": step.filtered_score,
                "gradient": step.gradient,
                "curvature": step.curvature,
                "uncertainty": step.uncertainty,
                "mode": step.mode,
            }
        )
    return rows


def import_session(
    db: Session, patient: Patient, clinician_id: int, reaches: list[recorded.Reach]
) -> FittingSession:
    """The imported session of `patient`, finished, with its reaches and result (flushed and
    audited, not committed)."""
    replayed = recorded.replay(reaches)
    p = replayed.personalizer
    safe = replayed.safe_range
    session = storage.create_session(
        db,
        patient.id,
        clinician_id,
        task_kind=TaskKind.imported,
        tuning=replayed.name,
        personalizer_settings=stored_settings(p),
        personalizer_state=p.changing_state,
        theta=safe.clamp(p.theta),
        theta_hat=p.theta_hat,
        planned_iterations=sum(r.score is not None for r in reaches),
        safe_range=(safe.theta_min, safe.theta_max, safe.max_step),
        start_theta=reaches[0].theta,
        stop_when_confident=False,
    )
    rows = iteration_rows(replayed)
    scored = [r for r in rows if not r["discarded"]]
    columns = [[r[c] for r in scored] for c in ("theta_hat", "uncertainty", "theta", "score")]
    result = results.result_of(session, columns, len(rows))
    session = storage.finish_imported(db, session.id, rows, result)
    storage.audit(
        db,
        AuditAction.import_session,
        clinician_id,
        patient_id=patient.id,
        session_id=session.id,
        detail={"reaches": len(rows), "theta": result["theta"], "verdict": result["verdict"]},
    )
    return session
