"""Sign-in (OAuth2 password flow) and clinician accounts."""

from typing import Annotated

from fastapi import APIRouter, Depends, Request, status
from fastapi.security import OAuth2PasswordRequestForm

import storage
from backend.deps import AdminDep, ClinicianDep, DbDep, SettingsDep
from backend.errors import ApiError
from backend.schemas import ClinicianIn, ClinicianOut, Token
from backend.security import issue_token
from storage import Role

router = APIRouter(prefix="/api", tags=["auth"])


@router.post("/auth/token")
def sign_in(
    form: Annotated[OAuth2PasswordRequestForm, Depends()],
    request: Request,
    db: DbDep,
    settings: SettingsDep,
) -> Token:
    limiter = request.app.state.sign_in_limiter
    key = f"{form.username.strip().lower()}|{request.client.host if request.client else ''}"
    if (wait := limiter.retry_after(key)) > 0:
        seconds = int(wait) + 1
        raise ApiError(
            status.HTTP_429_TOO_MANY_REQUESTS,
            "too-many-sign-ins",
            f"too many failed sign-ins: try again in {seconds} s",
            {"Retry-After": str(seconds)},
            retry_after_s=seconds,
        )
    clinician = storage.authenticate(db, form.username, form.password)
    if clinician is None:
        limiter.failed(key)
        raise ApiError(status.HTTP_401_UNAUTHORIZED, "wrong-credentials", "wrong email or password")
    limiter.succeeded(key)
    storage.audit(db, "sign-in", clinician.id)
    db.commit()
    token = issue_token(clinician.id, settings.signing_key(), settings.token_minutes)
    return Token(access_token=token, expires_in=settings.token_minutes * 60)


@router.get("/auth/me")
def me(clinician: ClinicianDep) -> ClinicianOut:
    return ClinicianOut.model_validate(clinician)


@router.post("/clinicians", status_code=status.HTTP_201_CREATED)
def create_clinician(body: ClinicianIn, admin: AdminDep, db: DbDep) -> ClinicianOut:
    clinician = storage.create_clinician(
        db, body.email, body.password, body.display_name, Role(body.role)
    )
    storage.audit(db, "create-clinician", admin.id, detail={"clinician_id": clinician.id})
    db.commit()
    return ClinicianOut.model_validate(clinician)
