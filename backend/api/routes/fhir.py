"""FHIR R4 export: a patient's record or one session's as a Bundle (docs/fhir.md).

Audited like the other exports ("export", format "fhir"), in the one commit that ends the
request, after the bundle is built.
"""

from fastapi import APIRouter, Response
from fhir.resources.R4B.bundle import Bundle

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, PatientDep, SettingsDep
from backend.api.responses import RECORD, SIGNED_IN
from backend.api.routes.reports import document, provenance
from backend.views.fhir import bundle, record

router = APIRouter(prefix="/api", tags=["FHIR"], responses=SIGNED_IN | RECORD)
FHIR = {200: {"content": {bundle.MEDIA_TYPE: {}}}}


def _answer(
    db: DbDep, clinician: ClinicianDep, exported: Bundle, patient_id: int, session_id: int | None
) -> Response:
    of = "patient" if session_id is None else "session"
    storage.audit(
        db,
        "export",
        clinician.id,
        patient_id=patient_id,
        session_id=session_id,
        detail={"format": "fhir", "of": of},
    )
    db.commit()
    filename = f"synergyfit-{of}-{session_id or patient_id}.fhir.json"
    return document(exported.model_dump_json(), bundle.MEDIA_TYPE, filename)


@router.get("/patients/{patient_id}/fhir", response_class=Response, responses=FHIR)
def patient_fhir(
    patient: PatientDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """Patient, prosthesis, every session (Procedure), its scores, accepted θ and report."""
    found = record.patient_record(db, patient, provenance(db, settings, clinician))
    exported = bundle.patient_bundle(found, settings.fhir_patient_system)
    return _answer(db, clinician, exported, patient.id, None)


@router.get("/sessions/{session_id}/fhir", response_class=Response, responses=FHIR)
def session_fhir(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """One session as a Bundle, with the patient and prosthesis it refers to."""
    found = record.session_record(db, session.id, provenance(db, settings, clinician))
    exported = bundle.session_bundle(found, settings.fhir_patient_system)
    return _answer(db, clinician, exported, found.report.patient.id, session.id)
