"""Reports and exports: a session's CSV and JSON, session and patient PDFs.

Each request is audited ("export", with the format and what was exported) in the one commit
that ends it, after the document is built: a failed export leaves no entry.
"""

from fastapi import APIRouter, Response
from sqlalchemy.orm import Session

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, PatientDep, SettingsDep
from backend.api.responses import RECORD, SIGNED_IN
from backend.settings import Settings
from backend.views.reports import data, export, patient_pdf, session_pdf
from storage import Clinician, FittingSession

router = APIRouter(prefix="/api", tags=["reports"], responses=SIGNED_IN | RECORD)

PDF, CSV, JSON = "application/pdf", "text/csv; charset=utf-8", "application/json"


def provenance(db: Session, settings: Settings, clinician: Clinician) -> data.Provenance:
    """Who exported, from which clinic: the signed-in clinician's."""
    return data.Provenance(
        clinic=storage.get_clinic(db, clinician.clinic_id).name,
        generated_by=f"{clinician.display_name} ({clinician.email})",
        zone=settings.zone(),
    )


def document(body: str | bytes, media_type: str, filename: str) -> Response:
    disposition = {"Content-Disposition": f'attachment; filename="{filename}"'}
    return Response(body, media_type=media_type, headers=disposition)


def _session_export(
    session: FittingSession, what: str, clinician: Clinician, db: DbDep, settings: SettingsDep
) -> Response:
    session_id = session.id
    report = data.session_report(db, session_id, provenance(db, settings, clinician))
    render, media_type, suffix = {
        "csv": (export.session_csv, CSV, "csv"),
        "json": (export.session_json, JSON, "json"),
        "pdf": (session_pdf.render, PDF, "pdf"),
    }[what]
    body = render(report)
    storage.audit(
        db,
        "export",
        clinician.id,
        patient_id=report.patient.id,
        session_id=session_id,
        detail={"format": what, "of": "session"},
    )
    db.commit()
    return document(body, media_type, f"synergyfit-session-{session_id}.{suffix}")


@router.get(
    "/sessions/{session_id}/export.csv",
    response_class=Response,
    responses={200: {"content": {CSV: {}}}},
)
def session_csv(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """Every iteration of the session, every stored column (nested ones as JSON)."""
    return _session_export(session, "csv", clinician, db, settings)


@router.get(
    "/sessions/{session_id}/export.json",
    response_class=Response,
    responses={200: {"content": {JSON: {}}}},
)
def session_json(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """The session (all settings, seed, subject) and every iteration: enough to re-run it."""
    return _session_export(session, "json", clinician, db, settings)


@router.get(
    "/sessions/{session_id}/report.pdf",
    response_class=Response,
    responses={200: {"content": {PDF: {}}}},
)
def session_report(
    session: FittingSessionDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """The session report a clinician files: result, plots, fitted preference map."""
    return _session_export(session, "pdf", clinician, db, settings)


@router.get(
    "/patients/{patient_id}/report.pdf",
    response_class=Response,
    responses={200: {"content": {PDF: {}}}},
)
def patient_report(
    patient: PatientDep, clinician: ClinicianDep, db: DbDep, settings: SettingsDep
) -> Response:
    """The patient's sessions, personalized θ over time, and the latest session's summary."""
    body = patient_pdf.render(data.patient_report(db, patient, provenance(db, settings, clinician)))
    storage.audit(
        db, "export", clinician.id, patient_id=patient.id, detail={"format": "pdf", "of": "patient"}
    )
    db.commit()
    return document(body, PDF, f"synergyfit-patient-{patient.id}.pdf")
