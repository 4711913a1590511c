"""The audit log: who did what to which patient or session, and when."""

from collections.abc import Sequence
from datetime import datetime
from typing import Any

from sqlalchemy import or_, select
from sqlalchemy.orm import Session

from storage.models import AuditEntry, Clinician, Patient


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
    db: Session,
    *,
    patient_id: int | None = None,
    session_id: int | None = None,
    clinician_id: int | None = None,
    action: str | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    clinic_id: int | None = None,
    newest_first: bool = False,
    before: int | None = None,
    limit: int | None = None,
) -> Sequence[AuditEntry]:
    """Entries matching every filter given (`since` inclusive, `until` exclusive), in the
    order they were written (ids), oldest first unless `newest_first`; at most `limit` of
    them, older than entry `before` if given (a page). With `clinic_id`, only what a
    clinician of that clinic did or what concerned one of its patients."""
    query = select(AuditEntry).order_by(AuditEntry.id.desc() if newest_first else AuditEntry.id)
    if before is not None:
        query = query.where(AuditEntry.id < before)
    for column, value in (
        (AuditEntry.patient_id, patient_id),
        (AuditEntry.session_id, session_id),
        (AuditEntry.clinician_id, clinician_id),
        (AuditEntry.action, action),
    ):
        if value is not None:
            query = query.where(column == value)
    if since is not None:
        query = query.where(AuditEntry.at >= since)
    if until is not None:
        query = query.where(AuditEntry.at < until)
    if clinic_id is not None:
        query = query.where(
            or_(
                AuditEntry.clinician_id.in_(
                    select(Clinician.id).where(Clinician.clinic_id == clinic_id)
                ),
                AuditEntry.patient_id.in_(select(Patient.id).where(Patient.clinic_id == clinic_id)),
            )
        )
    return db.scalars(query.limit(limit)).all()
