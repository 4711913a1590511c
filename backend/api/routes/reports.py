"""Reports and exports: a session's CSV and JSON, session and patient PDFs.

Each request is audited ("export", with the format and what was exported) in the one commit
that ends it, after the document is built: a failed export leaves no entry. The JSON export
is streamed (a long session's trajectories are tens of megabytes): it is audited once its
session is read, before the first byte.

The report views are imported by the first request that needs them: matplotlib, reportlab,
pypdf and scipy.stats are about half of what a server imports, and every start would pay
them before it answers (1.5 s of CPU), whether or not it ever makes a report.
"""

from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

from fastapi import APIRouter, Request, Response
from fastapi.responses import StreamingResponse
from sqlalchemy.orm import Session

import storage
from backend.api.deps import ClinicianDep, DbDep, FittingSessionDep, PatientDep, SettingsDep
from backend.api.responses import RECORD, SIGNED_IN
from backend.contracts import AuditAction
from backend.settings import Settings
from storage import Clinician, FittingSession, Iteration

if TYPE_CHECKING:
    from backend.views.reports.data import Provenance, SessionReport

router = APIRouter(prefix="/api", tags=["reports"], responses=SIGNED_IN | RECORD)

PDF, CSV, JSON = "application/pdf", "text/csv; charset=utf-8", "application/json"
PAGE, PAGE_WITH_TRAJECTORIES = 200, 20
"""Iterations the JSON export reads at a time (a trajectory is up to 18,000 numbers)."""


def provenance(db: Session, settings: Settings, clinician: Clinician) -> "Provenance":
    """Who exported, from which clinic: the signed-in clinician's."""
    from backend.views.reports.data import Provenance

    return Provenance(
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
    from backend.views.reports import data, export, session_pdf

    session_id = session.id
    report = data.session_report(db, session_id, provenance(db, settings, clinician))
    render, media_type, suffix = {
        "csv": (export.session_csv, CSV, "csv"),
        "pdf": (session_pdf.render, PDF, "pdf"),
    }[what]
    body = render(report)
    _audit_export(db, clinician, report, {"format": what, "of": "session"})
    return document(body, media_type, f"synergyfit-session-{session_id}.{suffix}")


def _audit_export(
    db: Session, clinician: Clinician, report: "SessionReport", detail: dict[str, object]
) -> None:
    storage.audit(
        db,
        AuditAction.export,
        clinician.id,
        patient_id=report.patient.id,
        session_id=report.session.id,
        detail=detail,
    )
    db.commit()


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
    response_class=StreamingResponse,
    responses={200: {"content": {JSON: {}}}},
)
def session_json(
    request: Request,
    session: FittingSessionDep,
    clinician: ClinicianDep,
    db: DbDep,
    settings: SettingsDep,
    trajectories: bool = False,
) -> StreamingResponse:
    """The session (all settings, seed, subject) and every iteration: enough to re-run it;
    each iteration's trajectory too with `trajectories=true`. Streamed, a page of iterations
    at a time (audited before the first byte)."""
    from backend.views.reports import data, export

    report = data.session_report(
        db, session.id, provenance(db, settings, clinician), iterations=False
    )
    open_db = request.app.state.open_db

    def pages() -> Iterator[Sequence[Iteration]]:
        with open_db() as reader:
            size = PAGE_WITH_TRAJECTORIES if trajectories else PAGE
            yield from storage.iteration_pages(
                reader, session.id, trajectories=trajectories, size=size
            )

    pieces = export.session_json(report, pages(), trajectories=trajectories)
    detail = {"format": "json", "of": "session", "trajectories": trajectories}
    _audit_export(db, clinician, report, detail)
    disposition = f'attachment; filename="synergyfit-session-{session.id}.json"'
    return StreamingResponse(
        (piece.encode() for piece in pieces),
        media_type=JSON,
        headers={"Content-Disposition": disposition},
    )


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
    from backend.views.reports import data, patient_pdf

    body = patient_pdf.render(data.patient_report(db, patient, provenance(db, settings, clinician)))
    storage.audit(
        db,
        AuditAction.export,
        clinician.id,
        patient_id=patient.id,
        detail={"format": "pdf", "of": "patient"},
    )
    db.commit()
    return document(body, PDF, f"synergyfit-patient-{patient.id}.pdf")
