"""Patients, and creating their fitting sessions: a clinician sees their own clinic's only."""

from fastapi import APIRouter, status
from sqlalchemy import func, select
from sqlalchemy.orm import Session

import storage
from backend import fitting
from backend.deps import ClinicianDep, DbDep, LiveDep, PatientDep
from backend.responses import RECORD, SIGNED_IN, errors
from backend.schemas import PatientFields, PatientIn, PatientOut, SessionIn, SessionOut
from storage import FittingSession, Patient

router = APIRouter(prefix="/api/patients", tags=["patients"], responses=SIGNED_IN)


def patient_out(db: Session, patient: Patient) -> PatientOut:
    last = db.scalar(
        select(func.max(FittingSession.created_at)).where(FittingSession.patient_id == patient.id)
    )
    synergy = storage.accepted_synergy(db, patient.id)
    return PatientOut.model_validate(patient).model_copy(
        update={
            "personalized_theta": synergy and synergy.theta,
            "personalized_session_id": synergy and synergy.session_id,
            "last_session_at": last,
        }
    )


@router.post("", status_code=status.HTTP_201_CREATED, responses=errors(409))
def create_patient(body: PatientIn, clinician: ClinicianDep, db: DbDep) -> PatientOut:
    """A patient of the clinician's clinic (409 when the clinic already has the code)."""
    patient = storage.create_patient(
        db, body.code, clinician.id, **body.model_dump(exclude={"code"})
    )
    storage.audit(db, "create-patient", clinician.id, patient_id=patient.id)
    db.commit()
    return patient_out(db, patient)


@router.get("")
def list_patients(clinician: ClinicianDep, db: DbDep) -> list[PatientOut]:
    return [patient_out(db, p) for p in storage.list_patients(db, clinic_id=clinician.clinic_id)]


@router.get("/{patient_id}", responses=RECORD)
def get_patient(patient: PatientDep, db: DbDep) -> PatientOut:
    return patient_out(db, patient)


@router.patch("/{patient_id}", responses=RECORD)
def update_patient(
    patient: PatientDep, body: PatientFields, clinician: ClinicianDep, db: DbDep
) -> PatientOut:
    changes = body.model_dump(exclude_unset=True)
    for name, value in changes.items():
        setattr(patient, name, value)
    storage.audit(
        db,
        "update-patient",
        clinician.id,
        patient_id=patient.id,
        detail={"fields": sorted(changes)},
    )
    db.commit()
    return patient_out(db, patient)


@router.post(
    "/{patient_id}/sessions", status_code=status.HTTP_201_CREATED, responses=RECORD | errors(409)
)
def create_session(
    patient: PatientDep, body: SessionIn, clinician: ClinicianDep, db: DbDep, live: LiveDep
) -> SessionOut:
    session = fitting.create_session(db, patient, clinician.id, body)
    storage.audit(db, "create-session", clinician.id, patient_id=patient.id, session_id=session.id)
    db.commit()
    return live.session_out(db, session)


@router.get("/{patient_id}/sessions", responses=RECORD)
def list_sessions(patient: PatientDep, db: DbDep, live: LiveDep) -> list[SessionOut]:
    return [live.session_out(db, s) for s in storage.list_sessions(db, patient_id=patient.id)]
