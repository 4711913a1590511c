"""Dependencies the routes declare: settings, a database session, the signed-in clinician."""

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, status
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

import storage
from backend.errors import ApiError
from backend.events import Dashboards
from backend.live import Live
from backend.presence import Presence
from backend.security import InvalidToken, token_clinician_id
from backend.settings import Settings, get_settings
from backend.simulations import Simulations
from storage import Clinician, Role

oauth2 = OAuth2PasswordBearer(tokenUrl="/api/auth/token")

SettingsDep = Annotated[Settings, Depends(get_settings)]


def get_db(connection: HTTPConnection) -> Iterator[Session]:
    """One database session per request; the route commits (never this dependency)."""
    with connection.app.state.sessions() as db:
        yield db


DbDep = Annotated[Session, Depends(get_db)]


def get_live(connection: HTTPConnection) -> Live:
    return connection.app.state.live


def get_presence(connection: HTTPConnection) -> Presence:
    return connection.app.state.live.presence


def get_dashboards(connection: HTTPConnection) -> Dashboards:
    return connection.app.state.dashboards


def get_simulations(connection: HTTPConnection) -> Simulations:
    return connection.app.state.simulations


LiveDep = Annotated[Live, Depends(get_live)]
SimulationsDep = Annotated[Simulations, Depends(get_simulations)]
PresenceDep = Annotated[Presence, Depends(get_presence)]
DashboardsDep = Annotated[Dashboards, Depends(get_dashboards)]


def clinician_for_token(db: Session, settings: Settings, token: str) -> Clinician:
    """The active clinician a bearer token belongs to, else 401 saying why."""
    try:
        clinician_id = token_clinician_id(token, settings.signing_key())
        clinician = storage.get_clinician(db, clinician_id)
    except InvalidToken as error:
        raise unauthorized(error.code, str(error)) from None
    except storage.NotFound:
        raise unauthorized("sign-in-invalid", "no such clinician") from None
    if not clinician.active:
        raise unauthorized("account-deactivated", "this account is deactivated")
    return clinician


def unauthorized(code: str, detail: str) -> ApiError:
    return ApiError(status.HTTP_401_UNAUTHORIZED, code, detail, {"WWW-Authenticate": "Bearer"})


def current_clinician(
    db: DbDep, settings: SettingsDep, token: Annotated[str, Depends(oauth2)]
) -> Clinician:
    return clinician_for_token(db, settings, token)


ClinicianDep = Annotated[Clinician, Depends(current_clinician)]


def current_admin(clinician: ClinicianDep) -> Clinician:
    if clinician.role != Role.admin:
        raise ApiError(status.HTTP_403_FORBIDDEN, "admin-only", "only an admin can do this")
    return clinician


AdminDep = Annotated[Clinician, Depends(current_admin)]
