"""Patients, and creating their fitting sessions: a clinician sees their own clinic's only."""

from collections.abc import Callable
from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request, Response, status
from sqlalchemy import func, select
from sqlalchemy.orm import Session

import storage
from backend.api.deps import ClinicianDep, DbDep, LifecycleDep, LiveDep, PatientDep
from backend.api.errors import ApiError
from backend.api.paging import IdCursor, limit_query, page, paged
from backend.api.responses import RECORD, SIGNED_IN, errors
from backend.contracts import AuditAction, ErrorCode
from backend.live import imported
from backend.schemas import (
    PATIENT_CODE,
    LiveSessionOut,
    PatientFields,
    PatientIn,
    PatientOut,
    ProsthesisConfigurationOut,
    SessionIn,
    SessionOut,
)
from personalizer import recorded
from storage import FittingSession, Patient

router = APIRouter(prefix="/api/patients", tags=["patients"], responses=SIGNED_IN)


def patient_out(db: Session, patient: Patient) -> PatientOut:
    last = db.scalar(
        select(func.max(FittingSession.created_at)).where(FittingSession.patient_id == patient.id)
    )
    synergy = storage.accepted_synergy(db, patient.id)
    source = synergy and storage.get_session(db, synergy.session_id)
    live_id = storage.live_session_of(db, patient.id)
    live = None
    if live_id is not None:
        session = storage.get_session(db, live_id)
        live = LiveSessionOut(
            id=live_id,
            state=session.state,
            scored_reaches=storage.count_scored(db, live_id),
            iterations=session.planned_iterations,
        )
    return PatientOut.model_validate(patient).model_copy(
        update={
            "personalized_theta": synergy and synergy.theta,
            "personalized_session_id": synergy and synergy.session_id,
            "personalized_verdict": source and (source.result or {}).get("verdict"),
            "last_session_at": last,
            "live_session": live,
        }
    )


@router.post("", status_code=status.HTTP_201_CREATED, responses=errors(409))
def create_patient(body: PatientIn, clinician: ClinicianDep, db: DbDep) -> PatientOut:
    """A patient of the clinician's clinic (409 when the clinic already has the code)."""
    patient = storage.create_patient(
        db, body.code, clinician.id, **body.model_dump(exclude={"code"})
    )
    storage.audit(db, AuditAction.create_patient, clinician.id, patient_id=patient.id)
    db.commit()
    return patient_out(db, patient)


ShowArchived = Annotated[bool, Query(description="Archived ones too (each has `archived_at`)")]


PATIENTS_PAGE, PATIENTS_MAX = 100, 500
SESSIONS_PAGE, SESSIONS_MAX = 50, 200


@router.get("", responses=paged(PATIENTS_PAGE, PATIENTS_MAX))
def list_patients(
    clinician: ClinicianDep,
    db: DbDep,
    response: Response,
    include_archived: ShowArchived = False,
    limit: Annotated[int, limit_query(PATIENTS_PAGE, PATIENTS_MAX)] = PATIENTS_PAGE,
    cursor: Annotated[
        str | None, Query(max_length=64, pattern=PATIENT_CODE, description="`Next-Cursor`")
    ] = None,
) -> list[PatientOut]:
    """The clinic's patients by code, each with their running or paused session, if any; in
    pages (`backend.api.paging`)."""
    archived = None if include_archived else False
    patients = storage.list_patients(
        db, clinic_id=clinician.clinic_id, archived=archived, after=cursor, limit=limit + 1
    )
    return [patient_out(db, p) for p in page(response, patients, limit, lambda p: p.code)]


@router.get("/{patient_id}", responses=RECORD)
def get_patient(patient: PatientDep, db: DbDep) -> PatientOut:
    return patient_out(db, patient)


@router.get("/{patient_id}/prosthesis", responses=RECORD)
def prosthesis_history(patient: PatientDep, db: DbDep) -> list[ProsthesisConfigurationOut]:
    """Which θ was on which prosthesis (serial) since when: each accepted θ its device
    acknowledged, oldest first."""
    history = storage.prosthesis_history(db, patient.id)
    return [ProsthesisConfigurationOut.from_row(c) for c in history]


@router.patch("/{patient_id}", responses=RECORD)
def update_patient(
    patient: PatientDep, body: PatientFields, clinician: ClinicianDep, db: DbDep
) -> PatientOut:
    changes = body.model_dump(exclude_unset=True)
    for name, value in changes.items():
        setattr(patient, name, value)
    storage.audit(
        db,
        AuditAction.update_patient,
        clinician.id,
        patient_id=patient.id,
        detail={"fields": sorted(changes)},
    )
    db.commit()
    return patient_out(db, patient)


@router.post("/{patient_id}/archive", responses=RECORD | errors(409))
def archive_patient(patient: PatientDep, clinician: ClinicianDep, db: DbDep) -> PatientOut:
    """Take the patient out of the usual list, keeping every record (409 while one of their
    sessions is running or paused, with its `other_session_id`, or when already archived)."""
    return _archive(
        db, storage.archive_patient, AuditAction.archive_patient, patient.id, clinician.id
    )


@router.post("/{patient_id}/restore", responses=RECORD | errors(409))
def restore_patient(patient: PatientDep, clinician: ClinicianDep, db: DbDep) -> PatientOut:
    """Bring an archived patient back to the usual list (409 when not archived)."""
    return _archive(
        db, storage.restore_patient, AuditAction.restore_patient, patient.id, clinician.id
    )


def _archive(
    db: Session,
    change: Callable[[Session, int], Patient],
    action: AuditAction,
    patient_id: int,
    clinician_id: int,
) -> PatientOut:
    patient = change(db, patient_id)
    storage.audit(db, action, clinician_id, patient_id=patient_id)
    db.commit()
    return patient_out(db, patient)


@router.post(
    "/{patient_id}/sessions", status_code=status.HTTP_201_CREATED, responses=RECORD | errors(409)
)
def create_session(
    patient: PatientDep,
    body: SessionIn,
    clinician: ClinicianDep,
    db: DbDep,
    lifecycle: LifecycleDep,
) -> SessionOut:
    """A new session of the patient, ready to start (409 `another-session-live` with its
    `other_session_id` while another of theirs is running or paused)."""
    return lifecycle.create(db, patient, clinician.id, body)


async def csv_body(request: Request) -> bytes:
    """The request's body, read no further than one byte past `recorded.MAX_BYTES` (a larger
    file is refused by `recorded.decode` without being read whole)."""
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > recorded.MAX_BYTES:
            break
    return bytes(body)


CSV_BODY = {
    "requestBody": {
        "required": True,
        "content": {"text/csv": {"schema": {"type": "string"}}},
        "description": "One reach a line after a header: `theta`, `score`, optional `failed`.",
    }
}


@router.post(
    "/{patient_id}/sessions/import",
    status_code=status.HTTP_201_CREATED,
    responses=RECORD | errors(409),
    openapi_extra=CSV_BODY,
)
def import_session(
    patient: PatientDep,
    body: Annotated[bytes, Depends(csv_body)],
    clinician: ClinicianDep,
    db: DbDep,
    live: LiveDep,
    cost: Annotated[bool, Query(description="The score column is a cost: lower is better")] = False,
) -> SessionOut:
    """A session recorded by another system, from its CSV file (body `text/csv`: columns
    `theta` and `score`, or a cost with `cost=true`; an optional `failed`; at most 1000
    reaches, 1 MiB): stored as a finished, read-only session of task `imported` with its
    result. A file that cannot be read is a 422 `invalid-file` whose `line` names the line."""
    try:
        reaches = recorded.parse(recorded.decode(body), recorded.Columns(cost=cost))
    except recorded.RecordedFileError as error:
        raise ApiError(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            ErrorCode.invalid_file,
            str(error),
            line=error.line,
        ) from None
    session = imported.import_session(db, patient, clinician.id, reaches)
    db.commit()
    return live.session_out(db, session)


@router.get("/{patient_id}/sessions", responses=RECORD | paged(SESSIONS_PAGE, SESSIONS_MAX))
def list_sessions(
    patient: PatientDep,
    db: DbDep,
    live: LiveDep,
    response: Response,
    include_archived: ShowArchived = False,
    limit: Annotated[int, limit_query(SESSIONS_PAGE, SESSIONS_MAX)] = SESSIONS_PAGE,
    cursor: IdCursor = None,
) -> list[SessionOut]:
    """The patient's sessions, newest first; in pages (`backend.api.paging`)."""
    archived = None if include_archived else False
    sessions = storage.list_sessions(
        db, patient_id=patient.id, archived=archived, before=cursor, limit=limit + 1
    )
    return [live.session_out(db, s) for s in page(response, sessions, limit, lambda s: s.id)]
