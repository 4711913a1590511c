"""Patients: pseudonymous records. Add and flush, never commit (the caller's use case does).

A patient belongs to the clinic of the clinician who registered them; every look-up given a
`clinic_id` finds only that clinic's patients, so a patient of another clinic is `NotFound`,
exactly like one that does not exist.
"""

from collections.abc import Sequence

from sqlalchemy import exists, func, select
from sqlalchemy.orm import Session

from storage.errors import AlreadyExists, NotFound, PatientHasSessions
from storage.models import AmputationLevel, Clinician, FittingSession, Patient, Side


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
    amputation_level: AmputationLevel | None = None,
    residual_limb_cm: float | None = None,
    prosthesis_model: str | None = None,
    prosthesis_serial: str | None = None,
) -> Patient:
    """A new patient of the clinic of `created_by_id`; the code is unique within it, whatever
    its case (codes are ASCII: ``LA-1`` and ``la-1`` are one code)."""
    clinic_id = db.get_one(Clinician, created_by_id).clinic_id
    taken = select(Patient.id).where(
        Patient.clinic_id == clinic_id, func.lower(Patient.code) == code.lower()
    )
    if db.scalars(taken).first() is not None:
        raise AlreadyExists(f"a patient with code {code!r} exists")
    patient = Patient(
        clinic_id=clinic_id,
        code=code,
        created_by_id=created_by_id,
        display_name=display_name,
        side=side,
        upper_arm_cm=upper_arm_cm,
        forearm_cm=forearm_cm,
        notes=notes,
        amputation_level=amputation_level,
        residual_limb_cm=residual_limb_cm,
        prosthesis_model=prosthesis_model,
        prosthesis_serial=prosthesis_serial,
    )
    db.add(patient)
    db.flush()
    return patient


def get_patient(db: Session, patient_id: int, *, clinic_id: int | None = None) -> Patient:
    patient = db.get(Patient, patient_id)
    if patient is None or clinic_id not in (None, patient.clinic_id):
        raise NotFound("patient", patient_id)
    return patient


def get_patient_by_code(db: Session, code: str, *, clinic_id: int | None = None) -> Patient:
    """The patient with this code (in `clinic_id`; without one, a code two clinics use is
    refused as ambiguous)."""
    query = select(Patient).where(Patient.code == code)
    if clinic_id is not None:
        query = query.where(Patient.clinic_id == clinic_id)
    found = db.scalars(query.limit(2)).all()
    if len(found) != 1:
        raise NotFound("patient" if not found else "patient (in several clinics)", code)
    return found[0]


def list_patients(
    db: Session,
    *,
    clinic_id: int | None = None,
    archived: bool | None = None,
    after: str | None = None,
    limit: int | None = None,
) -> Sequence[Patient]:
    """By code; `archived` False leaves archived patients out (True: only them; None: all);
    the first `limit` whose code sorts after `after` (a page)."""
    query = select(Patient).order_by(Patient.code)
    if clinic_id is not None:
        query = query.where(Patient.clinic_id == clinic_id)
    if archived is not None:
        query = query.where(Patient.archived_at.is_not(None) == archived)
    if after is not None:
        query = query.where(Patient.code > after)
    return db.scalars(query.limit(limit)).all()


def delete_patient(db: Session, patient_id: int) -> None:
    """Delete a patient who has no fitting session; one who has is refused, never cascaded.

    The foreign key from `fitting_sessions` refuses it too, should anything bypass this.
    """
    patient = get_patient(db, patient_id)
    if db.scalar(select(exists().where(FittingSession.patient_id == patient_id))):
        raise PatientHasSessions(f"patient {patient.code!r} has fitting sessions")
    db.delete(patient)
    db.flush()
