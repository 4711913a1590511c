from fastapi import APIRouter
from pydantic import BaseModel

from backend.api.deps import ClinicianDep, SettingsDep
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
def clinic(clinician: ClinicianDep, settings: SettingsDep) -> Clinic:
    """The clinic's name and time zone, for the dashboard."""
    return Clinic(name=settings.clinic_name, timezone=settings.clinic_timezone)
