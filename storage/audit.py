"""The audit log: who did what to which patient or session, and when."""

from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from storage.models import AuditEntry


def audit(
    db: Session,
    action: str,
    clinician_id: int | None,
    *,
    patient_id: int | None = None,
    session_id: int | None = None,
    detail: dict[str, Any] | None = None,
) -> AuditEntry:
    """Add an entry to the caller's transaction, so it commits with the action it records."""
    entry = AuditEntry(
        action=action,
        clinician_id=clinician_id,
        patient_id=patient_id,
        session_id=session_id,
        detail=detail,
    )
    db.add(entry)
    return entry


def audit_log(
    db: Session, *, patient_id: int | None = None, session_id: int | None = None
) -> Sequence[AuditEntry]:
    query = select(AuditEntry).order_by(AuditEntry.at, AuditEntry.id)
    if patient_id is not None:
        query = query.where(AuditEntry.patient_id == patient_id)
    if session_id is not None:
        query = query.where(AuditEntry.session_id == session_id)
    return db.scalars(query).all()
