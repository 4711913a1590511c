"""FHIR R4 export: a patient's record or one session's as a Bundle (docs/fhir.md).

Audited like the other exports ("export", format "fhir"), in the one commit that ends the
request, after the bundle is built.
"""

from fastapi import APIRouter, Response

import storage
from backend.deps import ClinicianDep, DbDep, SettingsDep
from backend.fhir import bundle, record
from backend.routes.reports import document, provenance

router = APIRouter(prefix="/api", tags=["FHIR"])
FHIR = {200: {"content": {bundle.MEDIA_TYPE: {}}}}


@router.get("/patients/{patient_id}/fhir", response_class=Response, responses=FHIR)
def patient_fhir(
    patient_id: int, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """Patient, prosthesis, every session (Procedure), its scores, accepted θ and report."""
    patient = storage.get_patient(db, patient_id)
    found = record.patient_record(db, patient, provenance(settings, clinician))
    body = bundle.patient_bundle(found, settings.fhir_patient_system).model_dump_json()
    storage.audit(
        db,
        "export",
        clinician.id,
        patient_id=patient.id,
        detail={"format": "fhir", "of": "patient"},
    )
    db.commit()
    return document(body, bundle.MEDIA_TYPE, f"synergyfit-patient-{patient.id}.fhir.json")


@router.get("/sessions/{session_id}/fhir", response_class=Response, responses=FHIR)
def session_fhir(
    session_id: int, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """One session as a Bundle, with the patient and prosthesis it refers to."""
    found = record.session_record(db, session_id, provenance(settings, clinician))
    body = bundle.session_bundle(found, settings.fhir_patient_system).model_dump_json()
    storage.audit(
        db,
        "export",
        clinician.id,
        patient_id=found.report.patient.id,
        session_id=session_id,
        detail={"format": "fhir", "of": "session"},
    )
    db.commit()
    return document(body, bundle.MEDIA_TYPE, f"synergyfit-session-{session_id}.fhir.json")
