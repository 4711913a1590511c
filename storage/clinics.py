"""Clinics: the walls between patients. A clinician works in one clinic; a patient belongs to
the clinic of the clinician who registered them, and their sessions with them."""

from sqlalchemy import select
from sqlalchemy.orm import Session

from storage.errors import NotFound
from storage.models import Clinic


def create_clinic(db: Session, name: str) -> Clinic:
    clinic = Clinic(name=name)
    db.add(clinic)
    db.flush()
    return clinic


def get_clinic(db: Session, clinic_id: int) -> Clinic:
    clinic = db.get(Clinic, clinic_id)
    if clinic is None:
        raise NotFound("clinic", clinic_id)
    return clinic


def first_clinic(db: Session, name: str) -> Clinic:
    """The first clinic (a migrated database's default one), made with `name` if there is
    none yet: where the first admin and the demo clinician work."""
    clinic = db.scalars(select(Clinic).order_by(Clinic.id)).first()
    return clinic if clinic is not None else create_clinic(db, name)
