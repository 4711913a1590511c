"""Dependencies the routes declare: settings, a database session, the signed-in clinician,
ids in the path (bounded: an id no database can hold is a 422, not a crash)."""

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Path, WebSocket, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

import storage
from backend.api.errors import ApiError
from backend.api.security import InvalidToken, SignIn, token_sign_in
from backend.contracts import ErrorCode
from backend.live.events import Dashboards
from backend.live.lifecycle import Lifecycle
from backend.live.reach import Live
from backend.schemas import MAX_ID
from backend.settings import Settings, get_settings
from storage import Clinician, FittingSession, Patient, Role

oauth2 = OAuth2PasswordBearer(tokenUrl="/api/auth/token")

SettingsDep = Annotated[Settings, Depends(get_settings)]
SessionId = Annotated[int, Path(ge=1, le=MAX_ID)]
PatientId = Annotated[int, Path(ge=1, le=MAX_ID)]
ClinicianId = Annotated[int, Path(ge=1, le=MAX_ID)]

WEBSOCKET_PROTOCOL = "synergyfit"
"""The subprotocol a WebSocket client offers, with ``bearer.<token>`` beside it when it cannot
set an ``Authorization`` header (a browser): a token in the URL would be written to logs."""


def get_db(connection: HTTPConnection) -> Iterator[Session]:
    """One database session per request; the route commits (never this dependency)."""
    with connection.app.state.open_db() as db:
        yield db


DbDep = Annotated[Session, Depends(get_db)]


def get_live(connection: HTTPConnection) -> Live:
    return connection.app.state.live


def get_lifecycle(connection: HTTPConnection) -> Lifecycle:
    return connection.app.state.lifecycle


def get_dashboards(connection: HTTPConnection) -> Dashboards:
    return connection.app.state.dashboards


LiveDep = Annotated[Live, Depends(get_live)]
LifecycleDep = Annotated[Lifecycle, Depends(get_lifecycle)]
DashboardsDep = Annotated[Dashboards, Depends(get_dashboards)]


def signed_in(db: Session, settings: Settings, token: str) -> tuple[Clinician, SignIn]:
    """The active clinician a bearer token belongs to and its sign-in, else 401 saying why:
    a token signed out, or issued before its clinician's sign-ins were ended, is refused."""
    try:
        sign_in = token_sign_in(token, settings.signing_key())
        clinician = storage.get_clinician(db, sign_in.clinician_id)
    except InvalidToken as error:
        raise unauthorized(error.code, str(error)) from None
    except storage.NotFound:
        raise unauthorized(ErrorCode.sign_in_invalid, "no such clinician") from None
    if not clinician.active:
        raise unauthorized(ErrorCode.account_deactivated, "this account is deactivated")
    if sign_in.generation != clinician.sign_in_generation or storage.signed_out(
        db, sign_in.token_id
    ):
        raise unauthorized(ErrorCode.signed_out, "this sign-in has ended: sign in again")
    return clinician, sign_in


def websocket_token(websocket: WebSocket) -> str:
    """The bearer token of a WebSocket: its ``Authorization`` header, else its ``bearer.``
    subprotocol; "" when it has neither."""
    header = websocket.headers.get("authorization", "")
    if header[:7].lower() == "bearer ":
        return header[7:]
    offered = websocket.scope.get("subprotocols", [])
    return next((p.removeprefix("bearer.") for p in offered if p.startswith("bearer.")), "")


async def accept(websocket: WebSocket) -> None:
    """Accept, naming our subprotocol when the client offered it (a browser drops a socket
    whose answer names none of the protocols it asked for)."""
    offered = websocket.scope.get("subprotocols", [])
    await websocket.accept(
        subprotocol=WEBSOCKET_PROTOCOL if WEBSOCKET_PROTOCOL in offered else None
    )


def unauthorized(code: ErrorCode, detail: str) -> ApiError:
    return ApiError(status.HTTP_401_UNAUTHORIZED, code, detail, {"WWW-Authenticate": "Bearer"})


def current_clinician(
    db: DbDep, settings: SettingsDep, token: Annotated[str, Depends(oauth2)]
) -> Clinician:
    return signed_in(db, settings, token)[0]


def current_sign_in(
    db: DbDep, settings: SettingsDep, token: Annotated[str, Depends(oauth2)]
) -> SignIn:
    return signed_in(db, settings, token)[1]


ClinicianDep = Annotated[Clinician, Depends(current_clinician)]
SignInDep = Annotated[SignIn, Depends(current_sign_in)]


def current_admin(clinician: ClinicianDep) -> Clinician:
    if clinician.role != Role.admin:
        raise ApiError(status.HTTP_403_FORBIDDEN, ErrorCode.admin_only, "only an admin can do this")
    return clinician


AdminDep = Annotated[Clinician, Depends(current_admin)]


def clinic_patient(patient_id: PatientId, clinician: ClinicianDep, db: DbDep) -> Patient:
    """The patient, if of the clinician's clinic: another clinic's is a 404 like a missing one."""
    return storage.get_patient(db, patient_id, clinic_id=clinician.clinic_id)


def clinic_session(session_id: SessionId, clinician: ClinicianDep, db: DbDep) -> FittingSession:
    """The session, if its patient is of the clinician's clinic (else 404)."""
    return storage.get_session(db, session_id, clinic_id=clinician.clinic_id)


PatientDep = Annotated[Patient, Depends(clinic_patient)]
FittingSessionDep = Annotated[FittingSession, Depends(clinic_session)]
