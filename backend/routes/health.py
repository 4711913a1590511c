from fastapi import APIRouter
from pydantic import BaseModel

router = APIRouter(prefix="/api", tags=["health"])


class Health(BaseModel):
    status: str = "ok"


@router.get("/health")
def health() -> Health:
    """Liveness, for load balancers and compose; no patient data, no sign-in."""
    return Health()
