"""Administration, for admins only: the clinicians' accounts and the audit log.

Creating a clinician stays ``POST /api/clinicians`` (routes/auth.py). A clinician is
deactivated, never deleted (their sessions and audit entries name them); an admin cannot
deactivate their own account, so a clinic never locks its last admin out by mistake.
"""

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Query, status
from pydantic import Field

import storage
from backend.deps import AdminDep, DbDep
from backend.errors import ApiError
from backend.schemas import ClinicianOut, Out, Strict

router = APIRouter(prefix="/api", tags=["administration"])


class ClinicianChange(Strict):
    active: bool | None = None
    display_name: Annotated[str | None, Field(min_length=1, max_length=200)] = None
    role: Annotated[str | None, Field(pattern="^(clinician|admin)$")] = None


class NewPassword(Strict):
    password: Annotated[str, Field(min_length=10, max_length=200)]


class AuditOut(Out):
    id: int
    at: datetime
    clinician_id: int | None
    """None: the system (start-up, a resumed session)."""
    action: str
    patient_id: int | None
    session_id: int | None
    detail: dict[str, Any] | None


@router.get("/clinicians")
def list_clinicians(admin: AdminDep, db: DbDep) -> list[ClinicianOut]:
    return [ClinicianOut.model_validate(c) for c in storage.list_clinicians(db)]


@router.patch("/clinicians/{clinician_id}")
def change_clinician(
    clinician_id: int, body: ClinicianChange, admin: AdminDep, db: DbDep
) -> ClinicianOut:
    """Deactivate or reactivate (``active``), rename, or change the role of a clinician."""
    clinician = storage.get_clinician(db, clinician_id)
    changes = body.model_dump(exclude_unset=True)
    if clinician.id == admin.id and (changes.get("active") is False or "role" in changes):
        raise ApiError(
            status.HTTP_409_CONFLICT, "own-account", "an admin cannot deactivate or demote themself"
        )
    for name, value in changes.items():
        setattr(clinician, name, storage.Role(value) if name == "role" else value)
    storage.audit(
        db,
        "update-clinician",
        admin.id,
        detail={"clinician_id": clinician.id, "fields": sorted(changes)},
    )
    db.commit()
    return ClinicianOut.model_validate(clinician)


@router.post("/clinicians/{clinician_id}/password", status_code=status.HTTP_204_NO_CONTENT)
def reset_password(clinician_id: int, body: NewPassword, admin: AdminDep, db: DbDep) -> None:
    """Set a new password (tell it to the clinician another way); their sign-ins go on until
    they expire."""
    storage.set_password(db, clinician_id, body.password)
    storage.audit(db, "reset-password", admin.id, detail={"clinician_id": clinician_id})
    db.commit()


@router.get("/audit")
def audit_log(
    admin: AdminDep,
    db: DbDep,
    clinician_id: int | None = None,
    action: str | None = None,
    patient_id: int | None = None,
    session_id: int | None = None,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[AuditOut]:
    """Who did what, newest first, matching every filter given (`until` exclusive)."""
    entries = storage.audit_log(
        db,
        clinician_id=clinician_id,
        action=action,
        patient_id=patient_id,
        session_id=session_id,
        since=since,
        until=until,
        newest_first=True,
        limit=limit,
    )
    return [AuditOut.model_validate(e) for e in entries]
