"""A decision signed with the clinician's password: the same check as a sign-in
(`security.checked_password`: the same limit, counted per email and client, and the same
password pool), asked again of the clinician who is signed in."""

from fastapi import Request, status
from sqlalchemy.orm import Session

from backend.api.errors import ApiError
from backend.api.security import checked_password
from backend.contracts import ErrorCode
from storage import Clinician


async def confirm_signature(
    request: Request, db: Session, clinician: Clinician, password: str
) -> None:
    """The signed-in clinician's own password, confirming a decision; 401 `wrong-password`
    otherwise (the decision is not made, and the sign-in stands)."""
    try:
        signer = await checked_password(request, db, clinician.email, password, clinician.clinic_id)
    except ApiError as error:
        if error.status_code != status.HTTP_401_UNAUTHORIZED:
            raise
        signer = None
    if signer is None or signer.id != clinician.id:
        raise ApiError(
            status.HTTP_401_UNAUTHORIZED,
            ErrorCode.wrong_password,
            "wrong password: the decision was not signed and nothing changed",
        )
