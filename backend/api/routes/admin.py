"""Administration, for admins only: the clinicians' accounts and the audit log.

Creating a clinician stays ``POST /api/clinicians`` (routes/auth.py). An admin manages the
clinicians of their own clinic only (another clinic's is a 404, like a missing one). A
clinician is deactivated, never deleted (their sessions and audit entries name them), and
their sign-ins end and open live streams close at once, in every process (so too when they
are reactivated or their password is reset); an admin cannot deactivate their own account, so a
clinic never locks its last admin out by mistake.
"""

from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response, status
from pydantic import Field, model_validator
from sqlalchemy.orm import Session

import storage
from backend.api.deps import AdminDep, ClinicianId, DbDep
from backend.api.errors import ApiError
from backend.api.paging import IdCursor, limit_query, page, paged
from backend.api.responses import ADMIN, RECORD, SIGNED_IN, errors
from backend.contracts import AuditAction, ErrorCode
from backend.live import revocation
from backend.schemas import MAX_ID, ClinicianOut, Moment, Name, Out, Strict

router = APIRouter(prefix="/api", tags=["administration"], responses=SIGNED_IN | ADMIN)
RecordId = Annotated[int | None, Query(ge=1, le=MAX_ID)]


class ClinicianChange(Strict):
    """Only the fields sent change; a field sent as null is refused (none of them may be
    empty)."""

    active: bool | None = None
    display_name: Annotated[Name | None, Field(min_length=1, max_length=200)] = None
    role: Annotated[str | None, Field(pattern="^(clinician|admin)$")] = None

    @model_validator(mode="before")
    @classmethod
    def no_nulls(cls, body: Any) -> Any:
        if isinstance(body, dict):
            for name, value in body.items():
                if value is None:
                    raise ValueError(f"{name}: send a value, or leave the field out to keep it")
        return body


class NewPassword(Strict):
    password: Annotated[str, Field(min_length=10, max_length=200)]


class AuditOut(Out):
    id: int
    at: datetime
    clinician_id: int | None
    """None: the system (start-up, a resumed session)."""
    action: AuditAction
    patient_id: int | None
    session_id: int | None
    detail: dict[str, Any] | None


@router.get("/clinicians")
def list_clinicians(admin: AdminDep, db: DbDep) -> list[ClinicianOut]:
    clinicians = storage.list_clinicians(db, clinic_id=admin.clinic_id)
    return [ClinicianOut.model_validate(c) for c in clinicians]


@router.patch("/clinicians/{clinician_id}", responses=RECORD | errors(409))
def change_clinician(
    clinician_id: ClinicianId, body: ClinicianChange, admin: AdminDep, db: DbDep, request: Request
) -> ClinicianOut:
    """Deactivate or reactivate (``active``), rename, or change the role of a clinician of the
    admin's clinic; a deactivated clinician's open live streams are closed at once."""
    clinician = storage.get_clinician(db, clinician_id, clinic_id=admin.clinic_id)
    changes = body.model_dump(exclude_unset=True)
    if clinician.id == admin.id and (changes.get("active") is False or "role" in changes):
        raise ApiError(
            status.HTTP_409_CONFLICT,
            ErrorCode.own_account,
            "an admin cannot deactivate or demote themself",
        )
    ended = changes.get("active", clinician.active) != clinician.active
    for name, value in changes.items():
        setattr(clinician, name, storage.Role(value) if name == "role" else value)
    if ended:  # deactivated or reactivated: no token issued before survives
        end_sign_ins(db, clinician)
    storage.audit(
        db,
        AuditAction.update_clinician,
        admin.id,
        detail={"clinician_id": clinician.id, "fields": sorted(changes)},
    )
    db.commit()
    if ended:
        request.app.state.revocations.revoke(revocation.clinician(clinician.id))
    return ClinicianOut.model_validate(clinician)


@router.post(
    "/clinicians/{clinician_id}/password",
    status_code=status.HTTP_204_NO_CONTENT,
    responses=RECORD,
)
def reset_password(
    clinician_id: ClinicianId, body: NewPassword, admin: AdminDep, db: DbDep, request: Request
) -> None:
    """Set a new password for a clinician of the admin's clinic (tell it to them another way);
    every sign-in of theirs ends, their open live streams close."""
    clinician = storage.get_clinician(db, clinician_id, clinic_id=admin.clinic_id)
    storage.set_password(db, clinician_id, body.password)
    end_sign_ins(db, clinician)
    storage.audit(db, AuditAction.reset_password, admin.id, detail={"clinician_id": clinician_id})
    db.commit()
    request.app.state.revocations.revoke(revocation.clinician(clinician_id))


def end_sign_ins(db: Session, clinician: storage.Clinician) -> None:
    """End every token of `clinician`, in every process once the caller commits (this
    process's sockets: revoke `revocation.clinician` after the commit)."""
    storage.end_sign_ins(db, clinician)
    revocation.announce(db, revocation.clinician(clinician.id))


AUDIT_PAGE, AUDIT_MAX = 200, 1000


@router.get("/audit", responses=paged(AUDIT_PAGE, AUDIT_MAX))
def audit_log(
    admin: AdminDep,
    db: DbDep,
    response: Response,
    clinician_id: RecordId = None,
    action: AuditAction | None = None,
    patient_id: RecordId = None,
    session_id: RecordId = None,
    since: Moment | None = None,
    until: Moment | None = None,
    limit: Annotated[int, limit_query(AUDIT_PAGE, AUDIT_MAX)] = AUDIT_PAGE,
    cursor: IdCursor = None,
) -> list[AuditOut]:
    """Who did what in the admin's clinic, newest first, matching every filter given
    (`until` exclusive); in pages (`backend.api.paging`)."""
    entries = storage.audit_log(
        db,
        clinic_id=admin.clinic_id,
        clinician_id=clinician_id,
        action=action,
        patient_id=patient_id,
        session_id=session_id,
        since=since,
        until=until,
        newest_first=True,
        before=cursor,
        limit=limit + 1,
    )
    return [AuditOut.model_validate(e) for e in page(response, entries, limit, lambda e: e.id)]
