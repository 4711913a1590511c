from fastapi import APIRouter
from pydantic import BaseModel

import storage
from backend.api.deps import ClinicianDep, DbDep, SettingsDep
from backend.api.responses import SIGNED_IN

router = APIRouter(prefix="/api", tags=["health"])


class Health(BaseModel):
    status: str = "ok"


class Clinic(BaseModel):
    name: str
    timezone: str
    """IANA zone of the clinic's times (reports, dashboard)."""


@router.get("/health")
def health() -> Health:
    """Liveness, for load balancers and compose; no patient data, no sign-in."""
    return Health()


@router.get("/clinic", responses=SIGNED_IN)
def clinic(clinician: ClinicianDep, db: DbDep, settings: SettingsDep) -> Clinic:
    """The signed-in clinician's clinic's name, and the time zone, for the dashboard."""
    name = storage.get_clinic(db, clinician.clinic_id).name
    return Clinic(name=name, timezone=settings.clinic_timezone)
