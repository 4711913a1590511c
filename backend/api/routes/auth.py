"""Sign-in (OAuth2 password flow) and clinician accounts."""

from typing import Annotated

from fastapi import APIRouter, Form, Request, status
from fastapi.concurrency import run_in_threadpool
from sqlalchemy.orm import Session

import storage
from backend.api.deps import AdminDep, ClinicianDep, DbDep, SettingsDep
from backend.api.errors import ApiError
from backend.api.responses import ADMIN, SIGNED_IN, errors
from backend.api.security import Busy, issue_token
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
    """An attempt counts against the limit of the (email, client) pair before the password
    is checked; the check waits in the password pool, never in the live path's threads."""
    client = request.client.host if request.client else ""
    key = f"{form.username.strip().lower()}|{client}"
    if (wait := request.app.state.sign_in_limiter.attempt(key)) > 0:
        seconds = int(wait) + 1
        raise ApiError(
            status.HTTP_429_TOO_MANY_REQUESTS,
            "too-many-sign-ins",
            f"too many failed sign-ins: try again in {seconds} s",
            {"Retry-After": str(seconds)},
            retry_after_s=seconds,
        )
    try:
        clinician = await request.app.state.passwords.run(
            storage.authenticate, db, form.username, form.password
        )
    except Busy as error:
        raise ApiError(
            status.HTTP_503_SERVICE_UNAVAILABLE, "sign-ins-busy", str(error), {"Retry-After": "1"}
        ) from None
    if clinician is None:
        raise ApiError(status.HTTP_401_UNAUTHORIZED, "wrong-credentials", "wrong email or password")
    request.app.state.sign_in_limiter.succeeded(key)
    await run_in_threadpool(_record_sign_in, db, clinician.id)
    token = issue_token(clinician.id, settings.signing_key(), settings.token_minutes)
    return Token(access_token=token, expires_in=settings.token_minutes * 60)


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
