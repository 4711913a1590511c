"""Patients: pseudonymous records. Add and flush, never commit (the caller's use case does)."""

from collections.abc import Sequence

from sqlalchemy import exists, select
from sqlalchemy.orm import Session

from storage.errors import AlreadyExists, NotFound, PatientHasSessions
from storage.models import FittingSession, Patient, Side


def create_patient(
    db: Session,
    code: str,
    created_by_id: int,
    *,
    display_name: str | None = None,
    side: Side | None = None,
    upper_arm_cm: float | None = None,
    forearm_cm: float | None = None,
    notes: str | None = None,
) -> Patient:
    if db.scalars(select(Patient.id).where(Patient.code == code)).first() is not None:
        raise AlreadyExists(f"a patient with code {code!r} exists")
    patient = Patient(
        code=code,
        created_by_id=created_by_id,
        display_name=display_name,
        side=side,
        upper_arm_cm=upper_arm_cm,
        forearm_cm=forearm_cm,
        notes=notes,
    )
    db.add(patient)
    db.flush()
    return patient


def get_patient(db: Session, patient_id: int) -> Patient:
    patient = db.get(Patient, patient_id)
    if patient is None:
        raise NotFound("patient", patient_id)
    return patient


def get_patient_by_code(db: Session, code: str) -> Patient:
    patient = db.scalars(select(Patient).where(Patient.code == code)).first()
    if patient is None:
        raise NotFound("patient", code)
    return patient


def list_patients(db: Session) -> Sequence[Patient]:
    return db.scalars(select(Patient).order_by(Patient.code)).all()


def delete_patient(db: Session, patient_id: int) -> None:
    """Delete a patient who has no fitting session; one who has is refused, never cascaded.

    The foreign key from `fitting_sessions` refuses it too, should anything bypass this.
    """
    patient = get_patient(db, patient_id)
    if db.scalar(select(exists().where(FittingSession.patient_id == patient_id))):
        raise PatientHasSessions(f"patient {patient.code!r} has fitting sessions")
    db.delete(patient)
    db.flush()
