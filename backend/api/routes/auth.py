"""Sign-in (OAuth2 password flow) and clinician accounts."""

from typing import Annotated

from fastapi import APIRouter, Form, Request, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

import storage
from backend.api.deps import AdminDep, ClinicianDep, DbDep, SettingsDep, SignInDep
from backend.api.responses import ADMIN, SIGNED_IN, errors
from backend.api.security import checked_password, issue_token
from backend.live import revocation
from backend.schemas import ClinicianIn, ClinicianOut, SignInForm, Token
from storage import Role

router = APIRouter(prefix="/api", tags=["auth"])


def _record_sign_in(db: Session, clinician_id: int) -> None:
    storage.audit(db, "sign-in", clinician_id)
    db.commit()


@router.post("/auth/token", responses=errors(400, 401, 422, 429, 503))
async def sign_in(
    form: Annotated[SignInForm, Form()], request: Request, db: DbDep, settings: SettingsDep
) -> Token:
    """The password is checked by `security.checked_password`: rate-limited per (email,
    client), off the live path's threads."""
    clinician = await checked_password(request, db, form.username, form.password)
    await run_in_threadpool(_record_sign_in, db, clinician.id)
    token = issue_token(
        clinician.id, clinician.sign_in_generation, settings.signing_key(), settings.token_minutes
    )
    return Token(access_token=token, expires_in=settings.token_minutes * 60)


@router.post("/auth/sign-out", status_code=status.HTTP_204_NO_CONTENT, responses=SIGNED_IN)
def sign_out(sign_in: SignInDep, db: DbDep, request: Request) -> None:
    """End this token's sign-in (its open live streams close), in every process; the
    clinician's other sign-ins go on."""
    storage.sign_out(db, sign_in.token_id, sign_in.expires_at)
    grant = revocation.sign_in(sign_in.token_id)
    revocation.announce(db, grant)
    storage.audit(db, "sign-out", sign_in.clinician_id)
    db.commit()
    request.app.state.revocations.revoke(grant)


@router.get("/auth/me", responses=SIGNED_IN)
def me(clinician: ClinicianDep) -> ClinicianOut:
    return ClinicianOut.model_validate(clinician)


@router.post(
    "/clinicians", status_code=status.HTTP_201_CREATED, responses=SIGNED_IN | ADMIN | errors(409)
)
def create_clinician(body: ClinicianIn, admin: AdminDep, db: DbDep) -> ClinicianOut:
    """A clinician of the admin's own clinic (409 when the email is taken)."""
    clinician = storage.create_clinician(
        db,
        body.email,
        body.password,
        body.display_name,
        Role(body.role),
        clinic_id=admin.clinic_id,
    )
    storage.audit(db, "create-clinician", admin.id, detail={"clinician_id": clinician.id})
    db.commit()
    return ClinicianOut.model_validate(clinician)
