"""Sign-in (OAuth2 password flow) and clinician accounts."""

import secrets
from typing import Annotated

from fastapi import APIRouter, Form, Request, Response, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

import storage
from backend.api.deps import AdminDep, ClinicianDep, DbDep, SettingsDep, SignInDep
from backend.api.responses import ADMIN, SIGNED_IN, errors
from backend.api.security import DEVICE_COOKIE, checked_password, issue_token
from backend.contracts import AuditAction
from backend.live import revocation
from backend.schemas import ClinicianIn, ClinicianOut, SignInForm, Token
from storage import Role

router = APIRouter(prefix="/api", tags=["auth"])


DEVICE_DAYS = storage.sign_in_limits.KNOWN_DEVICE_DAYS


def _record_sign_in(db: Session, clinician_id: int, device: str) -> None:
    storage.audit(db, AuditAction.sign_in, clinician_id)
    storage.sign_in_limits.remember_device(db, device, clinician_id)
    db.commit()


@router.post("/auth/token", responses=errors(400, 401, 409, 422, 429, 503))
async def sign_in(
    form: Annotated[SignInForm, Form()],
    request: Request,
    response: Response,
    db: DbDep,
    settings: SettingsDep,
) -> Token:
    """The password is checked by `security.checked_password`: limited per (email, client)
    and per client, or per (email, browser) for a browser that signed this clinician in
    before, off the live path's threads. A success sets that browser's device cookie. One
    person with the same password in several clinics names the clinic (`clinic_id`) when the
    409 ``clinic-needed`` asks for it."""
    clinician = await checked_password(request, db, form.username, form.password, form.clinic_id)
    device = request.cookies.get(DEVICE_COOKIE, "")
    if not (device.isascii() and 32 <= len(device) <= 64):
        device = secrets.token_urlsafe(32)
    await run_in_threadpool(_record_sign_in, db, clinician.id, device)
    response.set_cookie(
        DEVICE_COOKIE,
        device,
        max_age=DEVICE_DAYS * 24 * 3600,
        path="/api/auth",
        secure=request.url.scheme == "https",
        httponly=True,
        samesite="strict",
    )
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
    storage.audit(db, AuditAction.sign_out, sign_in.clinician_id)
    db.commit()
    request.app.state.revocations.revoke(grant)


@router.get("/auth/me", responses=SIGNED_IN)
def me(clinician: ClinicianDep) -> ClinicianOut:
    return ClinicianOut.model_validate(clinician)


@router.post(
    "/clinicians", status_code=status.HTTP_201_CREATED, responses=SIGNED_IN | ADMIN | errors(409)
)
def create_clinician(body: ClinicianIn, admin: AdminDep, db: DbDep) -> ClinicianOut:
    """A clinician of the admin's own clinic: 409 when the clinic has an account with this
    email or one like it; another clinic's accounts make no difference to the answer."""
    clinician = storage.create_clinician(
        db,
        body.email,
        body.password,
        body.display_name,
        Role(body.role),
        clinic_id=admin.clinic_id,
    )
    storage.audit(db, AuditAction.create_clinician, admin.id, detail={"clinician_id": clinician.id})
    db.commit()
    return ClinicianOut.model_validate(clinician)
