"""FHIR R4 export: a patient's record or one session's as a Bundle (docs/fhir.md).

Audited like the other exports ("export", format "fhir"), in the one commit that ends the
request, after the bundle is built. Only sessions with a real patient (connected or
imported) are clinical records: a simulated one is left out of the patient's bundle, and its
own bundle is refused (409 `practice-session`).

The FHIR views are imported by the first export, as the report views are (`routes.reports`):
fhir.resources' models take about half a second of CPU to build.
"""

from typing import TYPE_CHECKING

from fastapi import APIRouter, Response, status

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, PatientDep, SettingsDep
from backend.api.errors import ApiError
from backend.api.responses import RECORD, SIGNED_IN, errors
from backend.api.routes.reports import document, provenance
from backend.contracts import AuditAction, ErrorCode

if TYPE_CHECKING:
    from fhir.resources.R4B.bundle import Bundle

router = APIRouter(prefix="/api", tags=["FHIR"], responses=SIGNED_IN | RECORD)
MEDIA_TYPE = "application/fhir+json"
"""What a FHIR export is served as (FHIR's own JSON media type)."""
FHIR = {200: {"content": {MEDIA_TYPE: {}}}}


def _answer(
    db: DbDep, clinician: ClinicianDep, exported: "Bundle", patient_id: int, session_id: int | None
) -> Response:
    of = "patient" if session_id is None else "session"
    storage.audit(
        db,
        AuditAction.export,
        clinician.id,
        patient_id=patient_id,
        session_id=session_id,
        detail={"format": "fhir", "of": of},
    )
    db.commit()
    filename = f"synergyfit-{of}-{session_id or patient_id}.fhir.json"
    return document(exported.model_dump_json(), MEDIA_TYPE, filename)


@router.get("/patients/{patient_id}/fhir", response_class=Response, responses=FHIR)
def patient_fhir(
    patient: PatientDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """Patient, prosthesis, every session with the patient (Procedure; simulated practice
    sessions left out), its scores, accepted θ and report."""
    from backend.views.fhir import bundle, record

    found = record.patient_record(db, patient, provenance(db, settings, clinician))
    exported = bundle.patient_bundle(found, settings.fhir_patient_system)
    return _answer(db, clinician, exported, patient.id, None)


@router.get("/sessions/{session_id}/fhir", response_class=Response, responses=FHIR | errors(409))
def session_fhir(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """One session as a Bundle, with the patient and prosthesis it refers to (409
    `practice-session` for a simulated one: it is not the patient's record)."""
    if session.task_kind not in storage.REAL_PATIENT_TASKS:
        raise ApiError(
            status.HTTP_409_CONFLICT,
            ErrorCode.practice_session,
            f"session {session.id} is a simulated practice session, not the patient's "
            "clinical record: it has no FHIR export",
        )
    from backend.views.fhir import bundle, record

    found = record.session_record(db, session.id, provenance(db, settings, clinician))
    exported = bundle.session_bundle(found, settings.fhir_patient_system)
    return _answer(db, clinician, exported, found.report.patient.id, session.id)
